# ILC: behaviour cloning of the oracle, offline replay on every sequence, closed-loop runs
# in the virtual robot (recorded as MCAP bags, then ingested and evaluated like recordings),
# ONNX export for deployment.


rule policy_tuples:
    input:
        decompositions=expand(PATHS.relit, seq=TRAIN_SEQUENCES),
        schedules=expand(fill(PATHS.schedule, sched="oracle"), seq=TRAIN_SEQUENCES),
        scores=expand(PATHS.scores, seq=TRAIN_SEQUENCES),
    output:
        PATHS.tuples,
    params:
        sequences=lambda wc, input: shell_words(
            word
            for s, relit, schedule, scores in zip(
                TRAIN_SEQUENCES, input.decompositions, input.schedules, input.scores, strict=True
            )
            for word in ("--sequence", s, relit, schedule, "--scores", s, scores)
        ),
        stage=as_json_arg(policy_params()),
        frame_rate=config["policy"]["online"]["frame_rate_hz"],
        code=code_version("policy"),
    log:
        "logs/policy/tuples.log",
    benchmark:
        "benchmarks/policy/tuples.tsv"
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe policy-tuples {params.sequences} --out {output:q} "
        "--params {params.stage:q} --frame-rate-hz {params.frame_rate:q} > {log:q} 2>&1"


rule policy_train:
    input:
        tuples=rules.policy_tuples.output[0],
        clid=rules.clid_finetune.output.model,
    output:
        model=PATHS.policy_model,
        log_csv=PATHS.policy_train_log,
        summary=PATHS.policy_train_summary,
    params:
        stage=as_json_arg(policy_params()),
        code=code_version("policy"),
    log:
        "logs/policy/train.log",
    benchmark:
        "benchmarks/policy/train.tsv"
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe policy-train --tuples {input.tuples:q} --clid {input.clid:q} "
        "--out {output.model:q} --log-csv {output.log_csv:q} --summary {output.summary:q} "
        "--params {params.stage:q} --threads {threads} > {log:q} 2>&1"


rule policy_export:
    input:
        rules.policy_train.output.model,
    output:
        onnx=PATHS.policy_onnx,
        summary=PATHS.policy_onnx_summary,
    params:
        stage=as_json_arg(policy_params()),
        code=code_version("policy"),
    log:
        "logs/policy/export.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe export-onnx --model {input:q} --out {output.onnx:q} "
        "--summary {output.summary:q} --params {params.stage:q} > {log:q} 2>&1"


rule policy_replay:
    input:
        model=rules.policy_train.output.model,
        decomposition=PATHS.relit,
    output:
        fill(PATHS.schedule, sched="ilc"),
    params:
        stage=as_json_arg(policy_params()),
        frame_rate=config["policy"]["online"]["frame_rate_hz"],
        code=code_version("policy"),
    log:
        "logs/policy/replay/{seq}.log",
    benchmark:
        "benchmarks/policy/replay/{seq}.tsv"
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe rollout --model {input.model:q} --decomposition {input.decomposition:q} "
        "--out {output:q} --params {params.stage:q} --frame-rate-hz {params.frame_rate:q} "
        "> {log:q} 2>&1"


rule policy_evaluate:
    input:
        policy=rules.policy_replay.output[0],
        oracle=rules.oracle.output[0],
        scores=PATHS.scores,
        weights=oracle_weights_file(),
    output:
        PATHS.policy_eval,
    params:
        power=as_json(config["power"]),
        stage=as_json_arg(policy_params()),
        code=code_version("policy"),
    log:
        "logs/policy/eval/{seq}.log",
    benchmark:
        "benchmarks/policy/eval/{seq}.tsv"
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe policy-evaluate --policy-schedule {input.policy:q} "
        "--oracle-schedule {input.oracle:q} --scores {input.scores:q} --weights {input.weights:q} "
        "--power {params.power:q} --out {output:q} --params {params.stage:q} > {log:q} 2>&1"


rule online_run:
    input:
        model=lambda wc: PATHS.policy_model if wc.cond == "ilc" else [],
    output:
        bag=PATHS.online_bag,
        trace=PATHS.online_trace,
        insets=PATHS.online_insets,
        summary=PATHS.online_summary,
    params:
        controller=lambda wc, input: shell_words(
            ["--model", input.model] if wc.cond == "ilc"
            else ["--fixed-level", int(wc.cond[5:]) / 100]
        ),
        scenario=lambda wc: online_run_settings(wc.run)["scenario"],
        seed=lambda wc: online_run_settings(wc.run)["seed"],
        sim=as_json_arg(lambda wc: online_sim_params(wc.run)),
        power=as_json(config["power"]),
        stage=as_json_arg(policy_params()),
        code=code_version("policy"),
    log:
        "logs/online/{run}/{cond}.log",
    benchmark:
        "benchmarks/online/{run}/{cond}.tsv"
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe rollout-online {params.controller} --scenario {params.scenario:q} "
        "--seed {params.seed:q} --sim-params {params.sim:q} --out {output.bag:q} "
        "--trace {output.trace:q} --insets {output.insets:q} --summary {output.summary:q} "
        "--power {params.power:q} --params {params.stage:q} > {log:q} 2>&1"


use rule ingest_sequence as ingest_online with:
    input:
        bag=rules.online_run.output.bag,
    output:
        frames=PATHS.online_frames,
        gt=PATHS.online_gt,
    params:
        stage=as_json_arg(lambda wc: online_ingest_params()),
        code=code_version("ingest"),
    log:
        "logs/online/{run}/{cond}_ingest.log",
    benchmark:
        "benchmarks/online/{run}/{cond}_ingest.tsv"


use rule slam_render_recorded as slam_render_online with:
    input:
        frames=rules.ingest_online.output.frames,
    output:
        temp(directory(PATHS.slam_online_rendered)),
    log:
        "logs/slam/online/{run}/{cond}/render.log",
    benchmark:
        "benchmarks/slam/online/{run}/{cond}/render.tsv"


use rule slam_real as slam_online with:
    input:
        unpack(online_run_inputs),
    output:
        directory(fill(PATHS.slam_online_run, r="{r,\\d+}")),
    log:
        "logs/slam/online/{run}/{cond}/run{r}.log",
    benchmark:
        "benchmarks/slam/online/{run}/{cond}/run{r}.tsv"


use rule evaluate_condition as evaluate_online with:
    input:
        runs=lambda wc: [
            fill(PATHS.slam_online_run, run=wc.run, cond=wc.cond, r=r)
            for r in range(config["slam"]["repeats"])
        ],
        gt=rules.ingest_online.output.gt,
        levels=rules.ingest_online.output.frames,
    output:
        PATHS.online_eval,
    log:
        "logs/eval/online/{run}/{cond}.log",
    benchmark:
        "benchmarks/eval/online/{run}/{cond}.tsv"


rule online_figure:
    input:
        traces=expand(fill(PATHS.online_trace, run="{{run}}"), cond=ONLINE_CONDITIONS),
        insets=fill(PATHS.online_insets, cond="ilc"),
    output:
        report(PATHS.online_figure, caption="../report/ilc.rst", category="ILC"),
    params:
        traces=lambda wc, input: shell_words(
            word
            for c, trace in zip(ONLINE_CONDITIONS, input.traces, strict=True)
            for word in ("--trace", f"{c}={trace}")
        ),
        code=code_version("policy"),
    log:
        "logs/figures/ilc_{run}.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe policy-figure {params.traces} --insets {input.insets:q} "
        "--title {wildcards.run:q} --out {output:q} > {log:q} 2>&1"
