# lightning-pipe: Lightning (adaptive illumination control for robot perception) as a DAG.
# Stages: simulate -> ingest -> CLID relighting -> score caches -> oracle -> SLAM evaluation
# -> ILC policy -> tables and figures. Each rule calls `lightning-pipe <stage> ...`.
from snakemake.utils import min_version, validate

min_version("9.0")


configfile: "config.yaml"


validate(config, "workflow/schemas/config.schema.yaml")


include: "workflow/rules/common.smk"
include: "workflow/rules/sim.smk"
include: "workflow/rules/ingest.smk"
include: "workflow/rules/clid.smk"
include: "workflow/rules/scores.smk"
include: "workflow/rules/oracle.smk"
include: "workflow/rules/tuning.smk"
include: "workflow/rules/slam.smk"
include: "workflow/rules/policy.smk"
include: "workflow/rules/report.smk"


rule all:
    input:
        all_targets(),
    default_target: True
