# Shared helpers of the workflow: config checks, sequence lists, every artefact path (written
# once, in PATHS), input functions, and the code version of each stage (so that a change of
# a stage's code reruns it).
#
# Shell lines quote every interpolated value with {x:q}; the few params that hold several
# arguments (the *_args helpers below) quote each word themselves with shlex.quote.
import json
import os
import re
import shlex
from types import SimpleNamespace

from lightning_pipe.errors import ConfigError
from lightning_pipe.levels import level_tag
from lightning_pipe.slam.settings import WORKFLOW_KEYS as SLAM_WORKFLOW_KEYS
from lightning_pipe.workflow_support import (
    check_config,
    DEFAULT_MODEL,
    clid_variant_settings,
    code_version,
    decision_interval,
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
# CLID asks a cluster for a GPU only when config says so (clid.device: cuda); the plugin
# turns gpu=1 into --gpus=1 and ignores 0. Locally the resource is unlimited, so it is inert.
CLID_GPUS = 1 if str(config["clid"]["device"]).startswith("cuda") else 0
# Cores every job that runs ORB-SLAM3 claims (SLAM runs, tuning workers and the recheck): a
# stereo run keeps about 2.3 cores busy and is paced in real time, so at --cores 2 nothing
# runs beside one (slam.threads; docs/performance.md, "SLAM runs alone").
SLAM_THREADS = config["slam"]["threads"]


localrules: tune_init, fixed_weights, schedule_constant, score_merge, evaluate_condition, evaluate_online, policy_export, oracle_figure, online_figure, tables, figures  # cheap: not worth a cluster job (profiles/slurm)


# The real-capture conditions of an offline sequence (played as recorded, not relit).
RECORDED_COND_PATTERN = r"real\d{3}|recording|captured_oracle|captured_ilc"
RECORDED_COND = f"{{cond,{RECORDED_COND_PATTERN}}}"


wildcard_constraints:
    seq="|".join(re.escape(s) for s in SEQUENCES) if SEQUENCES else "NONE",
    ref=r"ref\d{3}",
    rec=r"capture|ref\d{3}|replay_oracle|replay_ilc",
    run="|".join(re.escape(r) for r in ONLINE_RUNS) if ONLINE_RUNS else "NONE",
    variant="|".join(re.escape(v) for v in config["clid_variants"]) or "NONE",
    cond=r"const\d{3}|feedback|oracle|ilc|real\d{3}|recording|fixed\d{3}|captured_oracle|captured_ilc",
    s=r"\d+",
    w=r"\d+",
    chunk=r"\d+",
    r=r"\d+",


# Every artefact of the workflow, once. Templates keep their wildcards; fill() sets some.
PATHS = SimpleNamespace(
    # the virtual robot's recordings (simulated sources only)
    capture_bag="data/sequences/{seq}.mcap",
    reference_bag="data/references/{seq}/{ref}.mcap",
    replay_bag="data/replay/{seq}/{sched}.mcap",
    static_sim="data/static",
    mit_sim="data/mit",
    # ingest
    frames="results/frames/{seq}/{rec}.parquet",
    gt="results/frames/{seq}/{rec}.tum",
    static="results/ingest/static.parquet",
    mit="results/ingest/mit.parquet",
    # CLID
    clid_pretrained="results/clid/pretrained.pt",
    clid_pretrain_log="results/clid/pretrain_log.csv",
    clid_model="results/clid/model.pt",
    clid_finetune_log="results/clid/finetune_log.csv",
    relit="results/relit/{seq}.parquet",
    relighting_dir="results/eval/relighting",
    relighting_table="results/eval/relighting/relighting",  # stems: .csv, .md, .tex
    relighting_sequences_table="results/eval/relighting/relighting_sequences",
    relighting_consistency_table="results/eval/relighting/relighting_consistency",
    relighting_figure="results/figures/relighting.png",
    clid_curve="results/eval/clid/clid_learning_curve",
    clid_curve_figure="results/figures/clid_learning_curve.png",
    clid_variant_pretrained="results/clid/variants/{variant}/pretrained.pt",
    clid_variant_pretrain_log="results/clid/variants/{variant}/pretrain_log.csv",
    clid_variant_model="results/clid/variants/{variant}/model.pt",
    clid_variant_finetune_log="results/clid/variants/{variant}/finetune_log.csv",
    clid_variant_dir="results/eval/relighting_variants/{variant}",
    clid_variant_eval="results/eval/relighting_variants/{variant}/relighting.csv",
    clid_variant_table="results/eval/relighting_variants/relighting_models",
    # scores, oracle, tuning
    score_chunk="results/scores/{seq}/chunk{chunk}.npz",
    scores="results/scores/{seq}.npz",
    schedule="results/schedules/{seq}/{sched}.parquet",
    oracle_figure="results/figures/oracle_{seq}.png",
    calibration="results/oracle/calibration.json",
    energy_terms="results/eval/energy/energy_terms",
    study="results/tuning/seed{s}/study.json",
    study_storage="results/tuning/study.sqlite",
    tuning_worker="results/tuning/seed{s}/worker{w}.json",
    tuning_work_dir="results/tuning/seed{s}/work{w}",
    tuning_recheck_dir="results/tuning/seed{s}/recheck",
    tuning_run_cache="results/tuning/slam_cache",
    tuned_weights="results/tuning/seed{s}/weights.yaml",
    tuning_seeds_table="results/eval/tuning/tuning_seeds",
    tuning_loso_table="results/eval/tuning/tuning_loso",
    tuning_figure="results/figures/tuning_convergence.png",
    fixed_weights="results/tuning/fixed_weights.yaml",
    # SLAM and evaluation
    vocabulary="results/slam/vocabulary/orbvoc.txt",
    vocabulary_summary="results/slam/vocabulary/summary.json",
    slam_run="results/slam/{seq}/{cond}/run{r}",
    slam_rendered="results/slam/{seq}/{cond}/rendered",
    slam_online_run="results/slam/online/{run}/{cond}/run{r}",
    slam_online_rendered="results/slam/online/{run}/{cond}/rendered",
    eval_dir="results/eval",
    condition_eval="results/eval/{seq}/{cond}.json",
    online_eval_dir="results/eval/online",
    online_eval="results/eval/online/{run}/{cond}.json",
    # ILC policy and its closed-loop runs
    tuples="results/policy/tuples.parquet",
    policy_model="results/policy/model.pt",
    policy_train_log="results/policy/train_log.csv",
    policy_train_summary="results/policy/train_summary.json",
    policy_onnx="results/policy/ilc.onnx",
    policy_onnx_summary="results/policy/onnx_summary.json",
    policy_eval="results/policy/eval/{seq}.json",
    online_bag="results/online/{run}/{cond}.mcap",
    online_trace="results/online/{run}/{cond}_levels.csv",
    online_insets="results/online/{run}/{cond}_insets.npz",
    online_summary="results/online/{run}/{cond}_summary.json",
    online_frames="results/online/{run}/{cond}.parquet",
    online_gt="results/online/{run}/{cond}.tum",
    online_figure="results/figures/ilc_{run}.png",
    # the paper's tables and the time budget of the run
    tables="results/tables",
    budget="results/budget/time_budget",
)


def fill(template, **values):
    """A path template with some wildcards set; the others stay wildcards (or constraints)."""
    for key, value in values.items():
        template = template.replace(f"{{{key}}}", str(value))
    return template


def shell_words(words):
    """Several shell arguments in one params entry, each quoted."""
    return " ".join(shlex.quote(str(w)) for w in words)


def seq_settings(seq):
    """The sequence's config entry merged over the recording defaults."""
    return sequence_settings(config, seq)


# The sequences the virtual robot records. Its rules' outputs (data/sequences/{seq}.mcap and
# the references beside it) are where a recorded sequence's bag may sit too: the simulator
# rules match only these names, so a user's bag there is an input, never a simulator job.
SIM_SEQ = "|".join(re.escape(s) for s in SEQUENCES if seq_settings(s)["source"] == "sim") or "NONE"


def reference_tags(seq):
    """Names of the fixed-level reference recordings of a sequence (ref000, ref100)."""
    return [level_tag("ref", k) for k in seq_settings(seq)["references"]]


def recording_path(wildcards):
    """The MCAP bag of a recording: simulator output or the user's file."""
    s = seq_settings(wildcards.seq)
    rec = getattr(wildcards, "rec", "capture")
    if rec == "capture":
        return s.get("path") or fill(PATHS.capture_bag, seq=wildcards.seq)
    if rec.startswith("replay_"):
        return fill(PATHS.replay_bag, seq=wildcards.seq, sched=rec.removeprefix("replay_"))
    refs = s.get("reference_paths") or {}
    return refs.get(rec) or fill(PATHS.reference_bag, seq=wildcards.seq, ref=rec)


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
    if s.get("intrinsics"):
        params["intrinsics"] = s["intrinsics"]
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


def score_weight_files():
    """Weight files the configured scorer or matcher loads (R2D2's ``weights``): inputs of
    the score jobs, so a checkpoint replaced at the same path reruns them."""
    blocks = (config["scores"].get("scorer") or {}, config["scores"].get("matcher") or {})
    return [b["weights"] for b in blocks if isinstance(b.get("weights"), str)]


def scores_params():
    block = {k: v for k, v in config["scores"].items() if k != "chunks"}
    return {**block, "levels": LEVELS, "seed": config["seed"]}


def oracle_params():
    block = {k: v for k, v in config["oracle"].items() if k != "weights"}
    return {**block, "levels": LEVELS, "power": config["power"], "seed": config["seed"]}


def oracle_solver_params():
    """oracle_params() less what only the figure (``figure``) and the feedback baseline
    (``feedback``) read: the calibration, the schedules and the energy table read neither,
    and a new calibration reruns the whole tuning study downstream."""
    return {k: v for k, v in oracle_params().items() if k not in ("figure", "feedback")}


def baseline_schedule_params(*keys):
    """The keys of oracle_params() that a baseline schedule reads (schedule-constant: levels;
    schedule-feedback: levels, feedback, seed). Not the weights, calibration or tracking risk:
    tuning or recalibrating the oracle must rerun none of the fixed baselines' schedules, nor
    their SLAM runs, whose bytes it cannot change."""
    block = oracle_params()
    return {k: block[k] for k in keys}


BASELINES_CODE = "oracle/baselines_cli.py"  # their commands' import closure: not the solver


def oracle_weights_file():
    """Tuned weights (Optuna) unless the config fixes them by hand."""
    if config["oracle"]["weights"] == "tuned":
        return fill(PATHS.tuned_weights, s=config["tuning"]["seed"])
    return PATHS.fixed_weights


def slam_params():
    """The slam block a run sees: not the repeat counts (how many runs there are is the DAG's
    business; changing it adds or drops runs and reruns none), nor the vocabulary keys, nor the
    cores a run claims (slam.threads: scheduling only). Its
    capture-noise seed is the master seed, the one the score caches and the sequence check
    draw relit frames with: one capture model, one image per frame, level and seed."""
    block = {k: v for k, v in config["slam"].items()
             if k != "repeats" and k not in SLAM_WORKFLOW_KEYS}
    return {**block, "seed": config["seed"]}


def vocabulary_file():
    """The project's own trained vocabulary, or the official ORBvoc.txt from config."""
    return config["slam"].get("vocabulary_path") or PATHS.vocabulary


def vocabulary_frames():
    return [fill(PATHS.frames, seq=s, rec="capture") for s in TRAIN_SEQUENCES]


def relit_conditions(seq):
    """Schedules of a sequence that SLAM runs on (relit from the decomposition)."""
    names = [*(level_tag("const", k) for k in LEVELS), "feedback", "oracle"]
    if config["policy"]["enabled"]:
        names.append("ilc")
    return names


def real_conditions(seq):
    """Real captures: the sequence's own recording (at its capture level), the fixed-level
    reference recordings and, for simulated sequences, the oracle's (and ILC's) schedules
    replayed on the virtual robot's camera."""
    names = ["recording", *(level_tag("real", k) for k in seq_settings(seq)["references"])]
    if seq_settings(seq)["source"] == "sim":
        names.append("captured_oracle")
        if config["policy"]["enabled"]:
            names.append("captured_ilc")
    return names


def condition_repeats(cond):
    """Headline conditions repeat ``slam.repeats`` times; the level sweep ``sweep_repeats``."""
    if cond.startswith("const") and cond not in ("const000", "const100"):
        return config["slam"]["sweep_repeats"]
    return config["slam"]["repeats"]


def relit_run_inputs(wildcards):
    """A relit run's inputs; the condition's rendered frames when it has several repeats."""
    inputs = {"decomposition": fill(PATHS.relit, seq=wildcards.seq),
              "schedule": fill(PATHS.schedule, seq=wildcards.seq, sched=wildcards.sched),
              "vocab": vocabulary_file()}
    if condition_repeats(wildcards.sched) > 1:
        inputs["rendered"] = fill(PATHS.slam_rendered, seq=wildcards.seq, cond=wildcards.sched)
    return inputs


def recorded_frames(wildcards):
    """The frame table a real-capture condition of an offline sequence plays as recorded."""
    return fill(PATHS.frames, seq=wildcards.seq, rec=recording_of_condition(wildcards.cond))


def recorded_run_inputs(wildcards):
    """A real-capture run's inputs; the condition's decoded frames when it has several repeats."""
    cond = wildcards.cond
    inputs = {"frames": recorded_frames(wildcards), "vocab": vocabulary_file()}
    if condition_repeats(cond) > 1:
        inputs["rendered"] = fill(PATHS.slam_rendered, seq=wildcards.seq, cond=cond)
    return inputs


def online_run_inputs(wildcards):
    """An online run's SLAM inputs; its decoded frames when it has several repeats."""
    inputs = {"frames": fill(PATHS.online_frames, run=wildcards.run, cond=wildcards.cond),
              "vocab": vocabulary_file()}
    if config["slam"]["repeats"] > 1:
        inputs["rendered"] = fill(PATHS.slam_online_rendered, run=wildcards.run,
                                  cond=wildcards.cond)
    return inputs


def rendered_arg(wildcards, input):
    """``--rendered DIR`` (quoted) when the run reads pre-rendered frames, else nothing."""
    return shell_words(["--rendered", input.rendered]) if "rendered" in input.keys() else ""


def recording_of_condition(cond):
    """The frame table (``rec``) a real-capture condition plays as recorded."""
    if cond == "recording":
        return "capture"
    if cond.startswith("real"):
        return f"ref{cond[4:]}"
    return f"replay_{cond[len('captured_'):]}"


def condition_inputs(wildcards):
    seq, cond = wildcards.seq, wildcards.cond
    runs = [fill(PATHS.slam_run, seq=seq, cond=cond, r=r) for r in range(condition_repeats(cond))]
    if re.fullmatch(RECORDED_COND_PATTERN, cond):
        rec = recording_of_condition(cond)
        return {"runs": runs, "gt": fill(PATHS.gt, seq=seq, rec=rec),
                "levels": fill(PATHS.frames, seq=seq, rec=rec)}
    return {"runs": runs, "gt": fill(PATHS.gt, seq=seq, rec="capture"),
            "levels": fill(PATHS.schedule, seq=seq, sched=cond)}


def tracking_risk_runs():
    """(sequence, level, run dir) of each training sequence's constant-level relit SLAM run:
    the tracking risk's curve (oracle/risk.py). Empty when the risk's weight is 0."""
    if not config["oracle"]["calibration"]["tracking_risk"]["weight"] > 0:
        return []
    return [(s, k, fill(PATHS.slam_run, seq=s, cond=level_tag("const", k), r=r))
            for s in TRAIN_SEQUENCES for k in LEVELS
            for r in range(condition_repeats(level_tag("const", k)))]


def relit_trust_runs():
    """(sequence, level, source, run dir) of each training sequence's SLAM runs at its
    reference levels other than the capture's: the relit constant schedule and the real
    recording of the same path (oracle/trust.py). Empty when the check is off."""
    if not config["oracle"]["calibration"]["relit_trust"]["enabled"]:
        return []
    out = []
    for s in TRAIN_SEQUENCES:
        settings = seq_settings(s)
        if abs(settings["capture_level"] - config["recording"]["capture_level"]) > 1e-9:
            raise ConfigError(f"sequences.{s}.capture_level",
                              "the relit-trust check (oracle.calibration.relit_trust) needs "
                              "every training sequence captured at recording.capture_level")
        for k in settings["references"]:
            if abs(k - settings["capture_level"]) < 1e-9:
                continue
            for source, cond in (("relit", level_tag("const", k)),
                                 ("recorded", level_tag("real", k))):
                out += [(s, k, source, fill(PATHS.slam_run, seq=s, cond=cond, r=r))
                        for r in range(condition_repeats(cond))]
    return out


def tuning_inputs(wildcards):
    return {
        "scores": [fill(PATHS.scores, seq=s) for s in TRAIN_SEQUENCES],
        "decompositions": [fill(PATHS.relit, seq=s) for s in TRAIN_SEQUENCES],
        "gt": [fill(PATHS.gt, seq=s, rec="capture") for s in TRAIN_SEQUENCES],
        "vocab": vocabulary_file(),
    }


def tuning_sequence_args(wildcards, input):
    """--sequence name=scores,decomposition,gt for each training sequence (the inputs)."""
    words = []
    for s, scores, decomposition, gt in zip(
        TRAIN_SEQUENCES, input.scores, input.decompositions, input.gt, strict=True
    ):
        words += ["--sequence", f"{s}={scores},{decomposition},{gt}"]
    return shell_words(words)


TUNING_SEEDS = [config["tuning"]["seed"], *config["tuning"].get("stability_seeds", [])]


def tuning_params_for(seed):
    """One study's tuning block: its seed (the primary seed or a stability seed), and no list
    of stability seeds. Each stability seed is a study of its own that reads nothing of the
    others, so adding or removing one must rerun none of the others, nor the primary study's
    oracle and SLAM runs downstream; only the report, which lists every seed, reads the list."""
    return {**config["tuning"], "seed": seed, "stability_seeds": []}


def tuning_trial_params(seed):
    """tuning_params_for(seed) less ``recheck``, which only tune-best reads: rechecking the
    top trials must not start the study again."""
    return {k: v for k, v in tuning_params_for(seed).items() if k != "recheck"}


def clid_params():
    return {**config["clid"], "seed": config["seed"]}


# The keys each CLID command reads (clid/train.py, clid/infer.py); the others take their
# defaults in the command. A change of fine-tuning, relighting or the evaluation must not
# retrain what does not read it (pre-training), nor a change of the evaluation or Fig. 2
# (``eval``, but the held-out curve's transitions) retrain or relight anything.
CLID_PRETRAIN_KEYS = ("device", "model", "pretrain", "loss")
CLID_FINETUNE_KEYS = ("device", "model", "finetune", "loss")
CLID_RELIGHT_KEYS = ("device", "model", "relight", "denoise")


def pretrain_subset(block):
    """The keys of a clid block that pre-training reads, with the master seed."""
    return {**{k: block[k] for k in CLID_PRETRAIN_KEYS}, "seed": config["seed"]}


def finetune_subset(block):
    """The keys of a clid block that fine-tuning reads: its held-out curve's transitions
    too, with the master seed."""
    return {**{k: block[k] for k in CLID_FINETUNE_KEYS},
            "eval": {"transitions": block["eval"]["transitions"]}, "seed": config["seed"]}


def clid_pretrain_params():
    return pretrain_subset(config["clid"])


def clid_finetune_params():
    return finetune_subset(config["clid"])


def clid_relight_params():
    return {k: config["clid"][k] for k in CLID_RELIGHT_KEYS}


CLID_VARIANTS = list(config["clid_variants"])


def clid_variant_params(wildcards):
    """The whole clid block of a Table I comparison variant (clid_variants.<name> over clid)."""
    return clid_variant_settings(config, wildcards.variant)


def clid_variant_pretrain_params(wildcards):
    return pretrain_subset(clid_variant_settings(config, wildcards.variant))


def clid_variant_finetune_params(wildcards):
    return finetune_subset(clid_variant_settings(config, wildcards.variant))


def clid_variant_init(wildcards):
    """The pre-trained checkpoint a variant fine-tunes from: the default's own when the
    variant changes nothing pre-training reads (no second pre-training of the same network)."""
    if clid_variant_pretrain_params(wildcards) == clid_pretrain_params():
        return PATHS.clid_pretrained
    return fill(PATHS.clid_variant_pretrained, variant=wildcards.variant)


def clid_variant_tables():
    """The default model's Table I, then each variant's, for the comparison table."""
    return {DEFAULT_MODEL: f"{PATHS.relighting_table}.csv",
            **{v: fill(PATHS.clid_variant_eval, variant=v) for v in CLID_VARIANTS}}


def clid_curve_enabled():
    return config["clid"]["finetune"]["curve_every"] > 0


def sequences_with_references():
    return [s for s in SEQUENCES if {0.0, 1.0} <= set(seq_settings(s)["references"])]


RELIGHT_EVAL_RECORDINGS = ("capture", "ref000", "ref100")


def relight_eval_inputs(wildcards):
    frames = [fill(PATHS.frames, seq=s, rec=r)
              for s in sequences_with_references() for r in RELIGHT_EVAL_RECORDINGS]
    return {"model": PATHS.clid_model, "static": PATHS.static, "frames": frames}


def relight_eval_sequence_args(wildcards, input):
    """--sequences name=capture,ref000,ref100 ... from the declared frame inputs."""
    names = sequences_with_references()
    if not names:
        return ""
    n = len(RELIGHT_EVAL_RECORDINGS)
    frames = list(input.frames)
    specs = [f"{s}={','.join(frames[i * n:(i + 1) * n])}" for i, s in enumerate(names)]
    return shell_words(["--sequences", *specs])


def policy_params():
    block = {k: v for k, v in config["policy"].items() if k not in ("enabled", "online")}
    return {**block, "levels": LEVELS, "decision_interval": decision_interval(config),
            "seed": config["seed"]}


def online_run_settings(run):
    return config["policy"]["online"]["runs"][run]


def static_sim_params():
    """The static stills' stage: levels, where the stills come from, and the recordings'
    sensor (``recording.sensor``): CLID fine-tunes on these stills as its own captures, so
    they must carry the noise of the camera whose frames it relights."""
    params = {"levels": config["static"]["levels"], **source_params(config["static"])}
    if config["recording"].get("sensor"):
        params["sensor"] = config["recording"]["sensor"]
    return params


def online_sim_params(run):
    """The simulator's parameters for an online run: the offline recordings' camera, sensor
    and topics (the policy must see the sensor it was trained on), the run's own length."""
    s = online_run_settings(run)
    params = {**config["sim"], "stereo": config["recording"]["stereo"],
              "topics": config["recording"]["topics"]}
    if s.get("frames"):
        params["frames"] = s["frames"]
    if config["recording"].get("sensor"):
        params["sensor"] = config["recording"]["sensor"]
    return params


def online_ingest_params():
    r = config["recording"]
    params = {"topics": r["topics"], "stereo": r["stereo"],
              "association_tolerance_ms": r["association_tolerance_ms"]}
    if r.get("sensor"):
        params["sensor"] = r["sensor"]
    return params


def static_root():
    src = config["static"]["source"]
    return PATHS.static_sim if src == "sim" else src


def mit_root():
    src = config["mit"]["source"]
    return PATHS.mit_sim if src == "sim" else src


def all_conditions():
    """Every condition evaluated on the offline sequences (relit schedules, real captures)."""
    names = relit_conditions(None)
    refs = sorted({c for s in SEQUENCES for c in real_conditions(s)})
    return names + refs


def eval_files():
    files = []
    for s in SEQUENCES:
        conds = relit_conditions(s) + real_conditions(s)
        files += [fill(PATHS.condition_eval, seq=s, cond=c) for c in conds]
    files += [fill(PATHS.online_eval, run=r, cond=c) for r in ONLINE_RUNS for c in ONLINE_CONDITIONS]
    return files


TABLE_FORMATS = (".csv", ".md", ".tex")


def table_inputs(wildcards):
    """The inputs of the tables job: every evaluation, and the tables other jobs wrote.

    ``extra`` and ``weights`` are not read by the command: they are here so that the main
    job's one target (``results/tables``) also builds the deployable ILC (ONNX and its
    training summary) and the tuned weights, and reruns the (one-second) tables job when
    they change.
    """
    copied = [stem + ext for stem in (PATHS.relighting_table, PATHS.relighting_sequences_table,
                                      PATHS.relighting_consistency_table)
              for ext in TABLE_FORMATS]
    extra = []
    if config["policy"]["enabled"]:
        extra += [fill(PATHS.policy_eval, seq=s) for s in SEQUENCES]
        extra += [PATHS.policy_onnx, PATHS.policy_train_summary]
    copied += [PATHS.energy_terms + ext for ext in TABLE_FORMATS]
    if clid_curve_enabled():
        copied += [PATHS.clid_curve + ext for ext in TABLE_FORMATS]
    if config["oracle"]["weights"] == "tuned":
        copied += [stem + ext for stem in (PATHS.tuning_seeds_table, PATHS.tuning_loso_table)
                   for ext in TABLE_FORMATS]
    policy_evals = [fill(PATHS.policy_eval, seq=s) for s in SEQUENCES] \
        if config["policy"]["enabled"] else []
    return {"evals": eval_files(), "include": copied, "extra": extra,
            "policy_evals": policy_evals, "weights": oracle_weights_file()}


def figure_inputs():
    figures = [PATHS.relighting_figure]
    if clid_curve_enabled():
        figures.append(PATHS.clid_curve_figure)
    figures += [fill(PATHS.oracle_figure, seq=s) for s in SEQUENCES]
    figures += [fill(PATHS.online_figure, run=r) for r in ONLINE_RUNS]
    if config["oracle"]["weights"] == "tuned":
        figures.append(PATHS.tuning_figure)
    return figures


def all_targets():
    return [PATHS.tables, *figure_inputs()]
