# lightning-pipe: Lightning (adaptive illumination control for robot perception) as a DAG.
# Stages: simulate -> ingest -> CLID relighting -> score caches -> oracle -> SLAM evaluation
# -> ILC policy -> tables and figures. Each rule calls `lightning-pipe <stage> ...`.
from snakemake.utils import min_version

min_version("9.0")


# A config file given with --configfile stands on its own: config.yaml is read only when
# none is given (Snakemake would otherwise merge the two, key by key). The config is
# validated against lightning_pipe/schemas/config.schema.yaml, and every default filled,
# by check_config in common.smk.
if not workflow.overwrite_configfiles:

    configfile: "config.yaml"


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
include: "workflow/rules/budget.smk"


rule all:
    input:
        all_targets(),
    default_target: True
