# Optuna (TPE) tuning of the oracle weights on the training sequences only. Each tuning seed
# is its own fresh, uniquely named study (the workers of one seed share it, so trials run as
# parallel jobs); the primary seed's best weights feed the oracle of every sequence, the
# stability seeds are reported beside it. SLAM runs of a schedule that an earlier trial
# already ran are reused from a cache keyed by the schedule's hash and the code version.

TUNING_CODE = code_version("tuning")


rule tune_init:
    input:
        unpack(tuning_inputs),
    output:
        study=PATHS.study,
    params:
        storage=PATHS.study_storage,
        stage=lambda wc: as_json(tuning_trial_params(int(wc.s))),
        code=TUNING_CODE,
    log:
        "logs/tuning/seed{s}/init.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe tune-init --storage {params.storage:q} --out {output.study:q} "
        "--params {params.stage:q} > {log:q} 2>&1"


rule tune_worker:
    input:
        unpack(tuning_inputs),
        study=rules.tune_init.output.study,
        calibration=PATHS.calibration,
    output:
        PATHS.tuning_worker,
    params:
        sequences=tuning_sequence_args,
        work_dir=PATHS.tuning_work_dir,
        run_cache=f"{PATHS.tuning_run_cache}/{TUNING_CODE}",
        levels=as_json(LEVELS),
        power=as_json(config["power"]),
        stage=lambda wc: as_json(tuning_trial_params(int(wc.s))),
        slam=as_json_arg({**slam_params(), "repeats": 1}),
        evaluation=as_json_arg(config["evaluation"]),
        code=TUNING_CODE,
    log:
        "logs/tuning/seed{s}/worker{w}.log",
    benchmark:
        "benchmarks/tuning/seed{s}/worker{w}.tsv"
    threads: SLAM_THREADS
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe tune-worker --study-file {input.study:q} --worker {wildcards.w:q} "
        "{params.sequences} --levels {params.levels:q} --power {params.power:q} "
        "--vocab {input.vocab:q} --work-dir {params.work_dir:q} "
        "--calibration {input.calibration:q} --run-cache {params.run_cache:q} "
        "--params {params.stage:q} --slam-params {params.slam:q} "
        "--eval-params {params.evaluation:q} --out {output:q} > {log:q} 2>&1"


rule tune_best:
    input:
        unpack(tuning_inputs),
        study=rules.tune_init.output.study,
        calibration=PATHS.calibration,
        workers=expand(PATHS.tuning_worker, w=range(config["tuning"]["workers"]),
                       allow_missing=True),
    output:
        PATHS.tuned_weights,
    params:
        sequences=tuning_sequence_args,
        work_dir=PATHS.tuning_recheck_dir,
        run_cache=f"{PATHS.tuning_run_cache}/{TUNING_CODE}",
        levels=as_json(LEVELS),
        power=as_json(config["power"]),
        stage=lambda wc: as_json(tuning_params_for(int(wc.s))),
        slam=as_json_arg({**slam_params(), "repeats": 1}),
        evaluation=as_json_arg(config["evaluation"]),
        code=TUNING_CODE,
    log:
        "logs/tuning/seed{s}/best.log",
    benchmark:
        "benchmarks/tuning/seed{s}/best.tsv"
    threads: SLAM_THREADS
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe tune-best --study-file {input.study:q} "
        "{params.sequences} --levels {params.levels:q} --power {params.power:q} "
        "--vocab {input.vocab:q} --work-dir {params.work_dir:q} "
        "--calibration {input.calibration:q} --run-cache {params.run_cache:q} "
        "--params {params.stage:q} --slam-params {params.slam:q} "
        "--eval-params {params.evaluation:q} --out {output:q} > {log:q} 2>&1"


rule tune_report:
    input:
        best=expand(PATHS.tuned_weights, s=TUNING_SEEDS),
        calibration=PATHS.calibration,
        eval_scores=[fill(PATHS.scores, seq=s) for s in EVAL_SEQUENCES],
    output:
        tables=multiext(PATHS.tuning_seeds_table, *TABLE_FORMATS)
        + multiext(PATHS.tuning_loso_table, *TABLE_FORMATS),
        figure=report(PATHS.tuning_figure, caption="../report/tuning.rst", category="Oracle"),
    params:
        eval_sequences=lambda wc, input: [
            w for s, p in zip(EVAL_SEQUENCES, input.eval_scores, strict=True)
            for w in ("--eval-sequence", f"{s}={p}")],
        stem=lambda wc, output: output.tables[0].removesuffix("_seeds.csv"),
        levels=as_json(LEVELS),
        power=as_json(config["power"]),
        stage=as_json(config["tuning"]),  # the whole block: the report lists every seed
        code=TUNING_CODE,
    log:
        "logs/tuning/report.log",
    benchmark:
        "benchmarks/tuning/report.tsv"
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe tune-report --best {input.best:q} {params.eval_sequences:q} "
        "--levels {params.levels:q} --power {params.power:q} "
        "--calibration {input.calibration:q} --params {params.stage:q} "
        "--out-stem {params.stem:q} --figure {output.figure:q} > {log:q} 2>&1"


rule fixed_weights:
    output:
        PATHS.fixed_weights,
    params:
        weights=lambda wc: as_json(config["oracle"]["weights"]),
        code=TUNING_CODE,
    log:
        "logs/tuning/fixed_weights.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe weights-file --weights {params.weights:q} --out {output:q} > {log:q} 2>&1"
