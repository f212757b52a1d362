# Optuna (TPE) tuning of the oracle weights on the training sequences only. Workers share
# one SQLite study (a fresh, uniquely named one per tuning run), so trials run as parallel
# jobs; the best trial's weights feed the oracle of every sequence.


rule tune_init:
    input:
        unpack(tuning_inputs),
    output:
        "results/tuning/study.json",
    params:
        stage=as_json_arg(config["tuning"]),
        code=code_version("tuning"),
    log:
        "logs/tuning/init.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe tune-init --storage results/tuning/study.sqlite --out {output} "
        "--params {params.stage:q} > {log} 2>&1"


rule tune_worker:
    input:
        unpack(tuning_inputs),
        study="results/tuning/study.json",
    output:
        "results/tuning/worker{w}.json",
    params:
        sequences=tuning_sequence_args,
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
        "lightning-pipe tune-worker --study-file {input.study} --worker {wildcards.w} "
        "{params.sequences} --levels {params.levels:q} --power {params.power:q} "
        "--vocab {input.vocab} --work-dir results/tuning/work{wildcards.w} "
        "--params {params.stage:q} --slam-params {params.slam:q} "
        "--eval-params {params.evaluation:q} --out {output} > {log} 2>&1"


rule tune_best:
    input:
        study="results/tuning/study.json",
        workers=expand("results/tuning/worker{w}.json", w=range(config["tuning"]["workers"])),
    output:
        "results/tuning/weights.yaml",
    params:
        code=code_version("tuning"),
    log:
        "logs/tuning/best.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe tune-best --study-file {input.study} --out {output} > {log} 2>&1"


rule fixed_weights:
    output:
        "results/tuning/fixed_weights.yaml",
    params:
        weights=lambda wc: as_json(config["oracle"]["weights"]),
    log:
        "logs/tuning/fixed_weights.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe weights-file --weights {params.weights:q} --out {output} > {log} 2>&1"
