# Optuna (TPE) tuning of the oracle weights on the training sequences only. Each tuning seed
# is its own fresh, uniquely named study (workers of one seed share it, so trials run as
# parallel jobs); the primary seed's best weights feed the oracle of every sequence, the
# stability seeds are reported beside it. SLAM runs of a schedule that an earlier trial
# already ran are reused from a cache keyed by the schedule's hash and the SLAM code version.


rule tune_init:
    input:
        unpack(tuning_inputs),
    output:
        "results/tuning/seed{s}/study.json",
    params:
        stage=lambda wc: as_json(tuning_params_for(int(wc.s))),
        code=code_version("tuning"),
    log:
        "logs/tuning/seed{s}/init.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe tune-init --storage results/tuning/study.sqlite --out {output} "
        "--params {params.stage:q} > {log} 2>&1"


rule tune_worker:
    input:
        unpack(tuning_inputs),
        study="results/tuning/seed{s}/study.json",
        calibration="results/oracle/calibration.json",
    output:
        "results/tuning/seed{s}/worker{w}.json",
    params:
        sequences=tuning_sequence_args,
        levels=as_json(LEVELS),
        power=as_json(config["power"]),
        stage=lambda wc: as_json(tuning_params_for(int(wc.s))),
        slam=as_json_arg({**slam_params(), "repeats": 1}),
        evaluation=as_json_arg(config["evaluation"]),
        code=TUNING_CODE,
    log:
        "logs/tuning/seed{s}/worker{w}.log",
    benchmark:
        "benchmarks/tuning/seed{s}/worker{w}.tsv"
    threads: 1
    resources:
        slam_slots=1,
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe tune-worker --study-file {input.study} --worker {wildcards.w} "
        "{params.sequences} --levels {params.levels:q} --power {params.power:q} "
        "--vocab {input.vocab} --work-dir results/tuning/seed{wildcards.s}/work{wildcards.w} "
        "--calibration {input.calibration} --run-cache results/tuning/slam_cache/{params.code} "
        "--params {params.stage:q} --slam-params {params.slam:q} "
        "--eval-params {params.evaluation:q} --out {output} > {log} 2>&1"


rule tune_best:
    input:
        study="results/tuning/seed{s}/study.json",
        workers=expand("results/tuning/seed{{s}}/worker{w}.json",
                       w=range(config["tuning"]["workers"])),
    output:
        "results/tuning/seed{s}/weights.yaml",
    params:
        code=code_version("tuning"),
    log:
        "logs/tuning/seed{s}/best.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe tune-best --study-file {input.study} --out {output} > {log} 2>&1"


rule tune_report:
    input:
        best=expand("results/tuning/seed{s}/weights.yaml", s=TUNING_SEEDS),
        calibration="results/oracle/calibration.json",
        eval_scores=[f"results/scores/{s}.npz" for s in EVAL_SEQUENCES],
    output:
        tables=multiext("results/eval/tuning/tuning_seeds", ".csv", ".md", ".tex")
        + multiext("results/eval/tuning/tuning_loso", ".csv", ".md", ".tex"),
        figure=report("results/figures/tuning_convergence.png",
                      caption="../report/tuning.rst", category="Oracle"),
    params:
        eval_sequences=lambda wc, input: " ".join(
            f"--eval-sequence {shlex.quote(s + '=' + p)}"
            for s, p in zip(EVAL_SEQUENCES, input.eval_scores)),
        levels=as_json(LEVELS),
        power=as_json(config["power"]),
        stage=as_json(tuning_params_for(config["tuning"]["seed"])),
        code=code_version("tuning"),
    log:
        "logs/tuning/report.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe tune-report --best {input.best} {params.eval_sequences} "
        "--levels {params.levels:q} --power {params.power:q} "
        "--calibration {input.calibration} --params {params.stage:q} "
        "--out-stem results/eval/tuning/tuning --figure {output.figure} > {log} 2>&1"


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
