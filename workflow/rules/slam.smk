# SLAM on every schedule (relit frames at the scheduled level) and on the real reference
# recordings, then the trajectory metrics (C, ATE, WRMSE, light, power) of each condition.


rule slam_vocabulary:
    input:
        frames=vocabulary_frames(),
    output:
        vocab=PATHS.vocabulary,
        summary=PATHS.vocabulary_summary,
    params:
        stage=as_json_arg(config["slam"]["vocabulary"]),
        orb=as_json_arg(config["slam"]["orb"]),
        code=code_version("slam"),
    log:
        "logs/slam/vocabulary.log",
    benchmark:
        "benchmarks/slam/vocabulary.tsv"
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe slam-vocab --frames {input.frames:q} --out {output.vocab:q} "
        "--summary {output.summary:q} --params {params.stage:q} --orb {params.orb:q} "
        "> {log:q} 2>&1"


# A condition with several repeats renders its frames once (all repeats see identical
# images: the capture noise is seeded by frame and level, not by repeat); a one-run condition
# renders inside its run.
rule slam_render:
    input:
        decomposition=PATHS.relit,
        schedule=PATHS.schedule,
    output:
        temp(directory(fill(PATHS.slam_rendered, cond="{sched,const\\d{3}|feedback|oracle|ilc}"))),
    params:
        stage=as_json_arg(slam_params()),
        code=code_version("slam"),
    log:
        "logs/slam/{seq}/{sched}/render.log",
    benchmark:
        "benchmarks/slam/{seq}/{sched}/render.tsv"
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe slam-render --decomposition {input.decomposition:q} "
        "--schedule {input.schedule:q} --out {output:q} --params {params.stage:q} > {log:q} 2>&1"


rule slam_relit:
    input:
        unpack(relit_run_inputs),
    output:
        directory(
            fill(PATHS.slam_run, cond="{sched,const\\d{3}|feedback|oracle|ilc}", r="{r,\\d+}")
        ),
    params:
        stage=as_json_arg(slam_params()),
        rendered=rendered_arg,
        code=code_version("slam"),
    log:
        "logs/slam/{seq}/{sched}/run{r}.log",
    benchmark:
        "benchmarks/slam/{seq}/{sched}/run{r}.tsv"
    threads: SLAM_THREADS
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe slam-run --decomposition {input.decomposition:q} "
        "--schedule {input.schedule:q} {params.rendered} --vocab {input.vocab:q} "
        "--out {output:q} --repeat {wildcards.r:q} --params {params.stage:q} > {log:q} 2>&1"


# Real captures, played as recorded: the fixed-level reference recordings (real{percent}),
# the sequence's own recording at its capture level (recording; for a recorded bag without
# reference runs, its only real-capture condition) and the schedules re-recorded by the
# virtual camera (captured_{sched}). A condition with several repeats decodes its frames to
# the engine's 8-bit images once (no noise is drawn for them: every repeat sees the same).
rule slam_render_recorded:
    input:
        frames=recorded_frames,
    output:
        temp(directory(fill(PATHS.slam_rendered, cond=RECORDED_COND))),
    params:
        stage=as_json_arg(slam_params()),
        code=code_version("slam"),
    log:
        "logs/slam/{seq}/{cond}/render.log",
    benchmark:
        "benchmarks/slam/{seq}/{cond}/render.tsv"
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe slam-render --frames {input.frames:q} --out {output:q} "
        "--params {params.stage:q} > {log:q} 2>&1"


rule slam_real:
    input:
        unpack(recorded_run_inputs),
    output:
        directory(fill(PATHS.slam_run, cond=RECORDED_COND, r="{r,\\d+}")),
    params:
        stage=as_json_arg(slam_params()),
        rendered=rendered_arg,
        code=code_version("slam"),
    log:
        "logs/slam/{seq}/{cond}/run{r}.log",
    benchmark:
        "benchmarks/slam/{seq}/{cond}/run{r}.tsv"
    threads: SLAM_THREADS
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe slam-run --frames {input.frames:q} {params.rendered} "
        "--vocab {input.vocab:q} --out {output:q} --repeat {wildcards.r:q} "
        "--params {params.stage:q} > {log:q} 2>&1"


rule evaluate_condition:
    input:
        unpack(condition_inputs),
    output:
        PATHS.condition_eval,
    params:
        stage=as_json_arg({**config["evaluation"], "power": config["power"]}),
        code=code_version("evaluation"),
    log:
        "logs/eval/{seq}/{cond}.log",
    benchmark:
        "benchmarks/eval/{seq}/{cond}.tsv"
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe evaluate-condition --gt {input.gt:q} --runs {input.runs:q} "
        "--schedule {input.levels:q} --out {output:q} --params {params.stage:q} > {log:q} 2>&1"
