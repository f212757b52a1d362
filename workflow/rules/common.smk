# Shared helpers of the workflow: config checks, sequence lists, input functions,
# and the code version of each stage (so that a change of a stage's code reruns it).
import json
import re

from lightning_pipe.workflow_support import (
    check_config,
    code_version,
    level_tag,
    sequence_settings,
)

check_config(config)

SEQUENCES = list(config["sequences"])
TRAIN_SEQUENCES = [s for s in SEQUENCES if config["sequences"][s]["role"] == "train"]
EVAL_SEQUENCES = [s for s in SEQUENCES if config["sequences"][s]["role"] == "eval"]
LEVELS = [float(k) for k in config["levels"]]


wildcard_constraints:
    seq="|".join(re.escape(s) for s in SEQUENCES) if SEQUENCES else "NONE",
    ref=r"ref\d{3}",
    rec=r"capture|ref\d{3}",


def seq_settings(seq):
    """The sequence's config entry merged over the recording defaults."""
    return sequence_settings(config, seq)


def reference_tags(seq):
    """Names of the fixed-level reference recordings of a sequence (ref000, ref100)."""
    return [level_tag("ref", k) for k in seq_settings(seq)["references"]]


def recording_path(wildcards):
    """The MCAP bag of a recording: simulator output or the user's file."""
    s = seq_settings(wildcards.seq)
    rec = getattr(wildcards, "rec", "capture")
    if rec == "capture":
        return s.get("path") or f"data/sequences/{wildcards.seq}.mcap"
    refs = s.get("reference_paths") or {}
    return refs.get(rec) or f"data/references/{wildcards.seq}/{rec}.mcap"


CONDA_ENV = "../../envs/environment.yaml"


def as_json(obj):
    """Stage parameters travel to the command line as one JSON argument."""
    return json.dumps(obj, sort_keys=True)


def as_json_arg(value):
    """A params entry holding JSON: a callable of wildcards, or a constant."""
    if callable(value):
        return lambda wildcards: as_json(value(wildcards))
    return as_json(value)


def ingest_params(seq, rec):
    s = seq_settings(seq)
    params = {
        "topics": s["topics"],
        "stereo": s["stereo"],
        "association_tolerance_ms": s["association_tolerance_ms"],
    }
    if s.get("sensor"):
        params["sensor"] = s["sensor"]
    if rec == "capture":
        params["capture_level"] = s["capture_level"]
    return params


def static_root():
    src = config["static"]["source"]
    return "data/static" if src == "sim" else src


def mit_root():
    src = config["mit"]["source"]
    return "data/mit" if src == "sim" else src


def all_targets():
    targets = [f"results/frames/{s}/capture.parquet" for s in SEQUENCES]
    targets += [f"results/frames/{s}/{r}.parquet" for s in SEQUENCES for r in reference_tags(s)]
    targets += ["results/ingest/static.parquet", "results/ingest/mit.parquet"]
    return targets
