# SLAM on every schedule (relit frames at the scheduled level) and on the real reference
# recordings, then the trajectory metrics (C, ATE, WRMSE, light, power) of each condition.


rule slam_vocabulary:
    input:
        frames=vocabulary_frames(),
    output:
        vocab="results/slam/vocabulary/orbvoc.txt",
        summary="results/slam/vocabulary/summary.json",
    params:
        stage=as_json_arg(config["slam"]["vocabulary"]),
        code=code_version("slam"),
    log:
        "logs/slam/vocabulary.log",
    benchmark:
        "benchmarks/slam/vocabulary.tsv"
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe slam-vocab --frames {input.frames} --out {output.vocab} "
        "--summary {output.summary} --params {params.stage:q} > {log} 2>&1"


rule slam_relit:
    input:
        decomposition="results/relit/{seq}.parquet",
        schedule="results/schedules/{seq}/{sched}.parquet",
        vocab=vocabulary_file(),
    output:
        directory("results/slam/{seq}/{sched,const\\d{3}|feedback|oracle|ilc}/run{r,\\d+}"),
    params:
        stage=as_json_arg(slam_params()),
        code=code_version("slam"),
    log:
        "logs/slam/{seq}/{sched}/run{r}.log",
    benchmark:
        "benchmarks/slam/{seq}/{sched}/run{r}.tsv"
    threads: 1
    resources:
        slam_slots=1,
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe slam-run --decomposition {input.decomposition} "
        "--schedule {input.schedule} --vocab {input.vocab} --out {output} "
        "--repeat {wildcards.r} --params {params.stage:q} > {log} 2>&1"


rule slam_real:
    input:
        frames="results/frames/{seq}/ref{percent}.parquet",
        vocab=vocabulary_file(),
    output:
        directory("results/slam/{seq}/real{percent,\\d{3}}/run{r,\\d+}"),
    params:
        stage=as_json_arg(slam_params()),
        code=code_version("slam"),
    log:
        "logs/slam/{seq}/real{percent}/run{r}.log",
    benchmark:
        "benchmarks/slam/{seq}/real{percent}/run{r}.tsv"
    threads: 1
    resources:
        slam_slots=1,
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe slam-run --frames {input.frames} --vocab {input.vocab} --out {output} "
        "--repeat {wildcards.r} --params {params.stage:q} > {log} 2>&1"


use rule slam_real as slam_captured with:
    input:
        frames="results/frames/{seq}/replay_{sched}.parquet",
        vocab=vocabulary_file(),
    output:
        directory("results/slam/{seq}/captured_{sched,oracle|ilc}/run{r,\\d+}"),
    log:
        "logs/slam/{seq}/captured_{sched}/run{r}.log",
    benchmark:
        "benchmarks/slam/{seq}/captured_{sched}/run{r}.tsv"


rule evaluate_condition:
    input:
        unpack(condition_inputs),
    output:
        "results/eval/{seq}/{cond}.json",
    params:
        stage=as_json_arg({**config["evaluation"], "power": config["power"]}),
        code=code_version("evaluation"),
    log:
        "logs/eval/{seq}/{cond}.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe evaluate-condition --gt {input.gt} --runs {input.runs} "
        "--schedule {input.levels} --out {output} --params {params.stage:q} > {log} 2>&1"
