# Optuna (TPE) tuning of the oracle weights on the training sequences only. Workers share
# one SQLite study (a fresh, uniquely named one per tuning run), so trials run as parallel
# jobs; the best trial's weights feed the oracle of every sequence.


rule tune_init:
    input:
        unpack(tuning_inputs),
    output:
        study=PATHS.study,
        storage=PATHS.study_storage,
    params:
        stage=as_json_arg(config["tuning"]),
        code=code_version("tuning"),
    log:
        "logs/tuning/init.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe tune-init --storage {output.storage:q} --out {output.study:q} "
        "--params {params.stage:q} > {log:q} 2>&1"


rule tune_worker:
    input:
        unpack(tuning_inputs),
        study=rules.tune_init.output.study,
    output:
        PATHS.tuning_worker,
    params:
        sequences=tuning_sequence_args,
        work_dir=PATHS.tuning_work_dir,
        levels=as_json(LEVELS),
        power=as_json(config["power"]),
        stage=as_json_arg(config["tuning"]),
        slam=as_json_arg({**slam_params(), "repeats": 1}),
        evaluation=as_json_arg(config["evaluation"]),
        code=code_version("tuning"),
    log:
        "logs/tuning/worker{w}.log",
    benchmark:
        "benchmarks/tuning/worker{w}.tsv"
    threads: 1
    resources:
        slam_slots=1,
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe tune-worker --study-file {input.study:q} --worker {wildcards.w:q} "
        "{params.sequences} --levels {params.levels:q} --power {params.power:q} "
        "--vocab {input.vocab:q} --work-dir {params.work_dir:q} "
        "--params {params.stage:q} --slam-params {params.slam:q} "
        "--eval-params {params.evaluation:q} --out {output:q} > {log:q} 2>&1"


rule tune_best:
    input:
        study=rules.tune_init.output.study,
        # the study file names the storage; the workers have written their trials there
        storage=rules.tune_init.output.storage,
        workers=expand(PATHS.tuning_worker, w=range(config["tuning"]["workers"])),
    output:
        PATHS.tuned_weights,
    params:
        code=code_version("tuning"),
    log:
        "logs/tuning/best.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe tune-best --study-file {input.study:q} --out {output:q} > {log:q} 2>&1"


rule fixed_weights:
    output:
        PATHS.fixed_weights,
    params:
        weights=lambda wc: as_json(config["oracle"]["weights"]),
    log:
        "logs/tuning/fixed_weights.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe weights-file --weights {params.weights:q} --out {output:q} > {log:q} 2>&1"
