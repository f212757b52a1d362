# Shared helpers of the workflow: config checks, sequence lists, input functions,
# and the code version of each stage (so that a change of a stage's code reruns it).
import json
import re

from lightning_pipe.workflow_support import (
    check_config,
    code_version,
    level_tag,
    sequence_settings,
    use_interpreter_scripts,
)

check_config(config)

# Rules call `lightning-pipe`; find the one installed beside this Snakemake even when the
# virtualenv is not activated (a conda env of --sdm conda still comes first inside its jobs).
use_interpreter_scripts()

SEQUENCES = list(config["sequences"])
TRAIN_SEQUENCES = [s for s in SEQUENCES if config["sequences"][s]["role"] == "train"]
EVAL_SEQUENCES = [s for s in SEQUENCES if config["sequences"][s]["role"] == "eval"]
LEVELS = [float(k) for k in config["levels"]]
ONLINE_RUNS = list(config["policy"]["online"]["runs"]) if config["policy"]["enabled"] else []
ONLINE_CONDITIONS = ["fixed000", "ilc", "fixed100"]


localrules: tune_init, tune_best, fixed_weights, schedule_constant, score_merge, evaluate_condition, evaluate_online, policy_export, oracle_figure, online_figure, tables, figures  # cheap: not worth a cluster job (profiles/slurm)


wildcard_constraints:
    seq="|".join(re.escape(s) for s in SEQUENCES) if SEQUENCES else "NONE",
    ref=r"ref\d{3}",
    rec=r"capture|ref\d{3}",
    run="|".join(re.escape(r) for r in ONLINE_RUNS) if ONLINE_RUNS else "NONE",
    cond=r"const\d{3}|feedback|oracle|ilc|real\d{3}|fixed\d{3}",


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


def sim_params(seq):
    """The simulator's parameters for a sequence (camera, sensor, length)."""
    s = seq_settings(seq)
    params = {**config["sim"], "stereo": s["stereo"], "topics": s["topics"]}
    if s.get("frames"):
        params["frames"] = s["frames"]
    if s.get("sensor"):
        params["sensor"] = s["sensor"]
    return params


def scores_params():
    block = {k: v for k, v in config["scores"].items() if k != "chunks"}
    return {**block, "levels": LEVELS, "seed": config["seed"]}


def oracle_params():
    block = {k: v for k, v in config["oracle"].items() if k != "weights"}
    return {**block, "levels": LEVELS, "power": config["power"], "seed": config["seed"]}


def oracle_weights_file():
    """Tuned weights (Optuna) unless the config fixes them by hand."""
    if config["oracle"]["weights"] == "tuned":
        return "results/tuning/weights.yaml"
    return "results/tuning/fixed_weights.yaml"


def slam_params():
    return {k: v for k, v in config["slam"].items()
            if k not in ("vocabulary", "sweep_repeats", "vocabulary_path")}


def vocabulary_file():
    """The project's own trained vocabulary, or the official ORBvoc.txt from config."""
    return config["slam"].get("vocabulary_path") or "results/slam/vocabulary/orbvoc.txt"


def vocabulary_frames():
    return [f"results/frames/{s}/capture.parquet" for s in TRAIN_SEQUENCES]


def relit_conditions(seq):
    """Schedules of a sequence that SLAM runs on (relit from the decomposition)."""
    names = [*(level_tag("const", k) for k in LEVELS), "feedback", "oracle"]
    if config["policy"]["enabled"]:
        names.append("ilc")
    return names


def real_conditions(seq):
    return [level_tag("real", k) for k in seq_settings(seq)["references"]]


def condition_repeats(cond):
    """Headline conditions repeat ``slam.repeats`` times; the level sweep ``sweep_repeats``."""
    if cond.startswith("const") and cond not in ("const000", "const100"):
        return config["slam"]["sweep_repeats"]
    return config["slam"]["repeats"]


def condition_inputs(wildcards):
    seq, cond = wildcards.seq, wildcards.cond
    runs = [f"results/slam/{seq}/{cond}/run{r}" for r in range(condition_repeats(cond))]
    if cond.startswith("real"):
        rec = f"ref{cond[4:]}"
        return {"runs": runs, "gt": f"results/frames/{seq}/{rec}.tum",
                "levels": f"results/frames/{seq}/{rec}.parquet"}
    return {"runs": runs, "gt": f"results/frames/{seq}/capture.tum",
            "levels": f"results/schedules/{seq}/{cond}.parquet"}


def tuning_inputs(wildcards):
    return {
        "scores": [f"results/scores/{s}.npz" for s in TRAIN_SEQUENCES],
        "decompositions": [f"results/relit/{s}.parquet" for s in TRAIN_SEQUENCES],
        "gt": [f"results/frames/{s}/capture.tum" for s in TRAIN_SEQUENCES],
        "vocab": vocabulary_file(),
    }


def tuning_sequence_args(wildcards):
    """--sequence name=scores,decomposition,gt for each training sequence."""
    return " ".join(
        f"--sequence {s}=results/scores/{s}.npz,results/relit/{s}.parquet,"
        f"results/frames/{s}/capture.tum"
        for s in TRAIN_SEQUENCES
    )


def clid_params():
    return {**config["clid"], "seed": config["seed"]}


def sequences_with_references():
    return [s for s in SEQUENCES if {0.0, 1.0} <= set(seq_settings(s)["references"])]


def relight_eval_inputs(wildcards):
    frames = []
    for s in sequences_with_references():
        frames += [f"results/frames/{s}/{r}.parquet" for r in ("capture", "ref000", "ref100")]
    return {"model": "results/clid/model.pt", "static": "results/ingest/static.parquet",
            "frames": frames}


def relight_eval_sequence_args(wildcards):
    names = sequences_with_references()
    if not names:
        return ""
    specs = " ".join(
        f"{s}=results/frames/{s}/capture.parquet,results/frames/{s}/ref000.parquet,"
        f"results/frames/{s}/ref100.parquet"
        for s in names
    )
    return f"--sequences {specs}"


def policy_params():
    block = {k: v for k, v in config["policy"].items() if k not in ("enabled", "online")}
    interval = round(config["policy"]["online"]["frame_rate_hz"]
                     / config["policy"]["online"]["control_hz"])
    return {**block, "levels": LEVELS, "decision_interval": interval,
            "seed": config["seed"]}


def online_run_settings(run):
    return config["policy"]["online"]["runs"][run]


def online_sim_params(run):
    s = online_run_settings(run)
    params = {**config["sim"], "stereo": config["recording"]["stereo"],
              "topics": config["recording"]["topics"]}
    if s.get("frames"):
        params["frames"] = s["frames"]
    return params


def online_ingest_params():
    r = config["recording"]
    return {"topics": r["topics"], "stereo": r["stereo"],
            "association_tolerance_ms": r["association_tolerance_ms"]}


def static_root():
    src = config["static"]["source"]
    return "data/static" if src == "sim" else src


def mit_root():
    src = config["mit"]["source"]
    return "data/mit" if src == "sim" else src


def all_conditions():
    """Every condition evaluated on the offline sequences (relit schedules, real refs)."""
    names = relit_conditions(None)
    refs = sorted({c for s in SEQUENCES for c in real_conditions(s)})
    return names + refs


def eval_files():
    files = []
    for s in SEQUENCES:
        conds = relit_conditions(s) + real_conditions(s)
        files += [f"results/eval/{s}/{c}.json" for c in conds]
    files += [f"results/eval/online/{r}/{c}.json" for r in ONLINE_RUNS for c in ONLINE_CONDITIONS]
    return files


def table_inputs(wildcards):
    copied = [
        f"results/eval/relighting/{stem}{ext}"
        for stem in ("relighting", "relighting_sequences")
        for ext in (".csv", ".md", ".tex")
    ]
    extra = []
    if config["policy"]["enabled"]:
        extra += [f"results/policy/eval/{s}.json" for s in SEQUENCES]
        extra += ["results/policy/ilc.onnx", "results/policy/train_summary.json"]
    return {"evals": eval_files(), "include": copied, "extra": extra,
            "weights": oracle_weights_file()}


def figure_inputs():
    figures = ["results/figures/relighting.png"]
    figures += [f"results/figures/oracle_{s}.png" for s in SEQUENCES]
    figures += [f"results/figures/ilc_{r}.png" for r in ONLINE_RUNS]
    return figures


def all_targets():
    return ["results/tables", *figure_inputs()]
