# ILC: behaviour cloning of the oracle, offline replay on every sequence, closed-loop runs
# in the virtual robot (recorded as MCAP bags, then ingested and evaluated like recordings),
# ONNX export for deployment.


rule policy_tuples:
    input:
        decompositions=expand("results/relit/{seq}.parquet", seq=TRAIN_SEQUENCES),
        schedules=expand("results/schedules/{seq}/oracle.parquet", seq=TRAIN_SEQUENCES),
    output:
        "results/policy/tuples.parquet",
    params:
        sequences=" ".join(
            f"--sequence {s} results/relit/{s}.parquet results/schedules/{s}/oracle.parquet"
            for s in TRAIN_SEQUENCES
        ),
        stage=as_json_arg(policy_params()),
        code=code_version("policy"),
    log:
        "logs/policy/tuples.log",
    benchmark:
        "benchmarks/policy/tuples.tsv"
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe policy-tuples {params.sequences} --output {output} "
        "--params {params.stage:q} > {log} 2>&1"


rule policy_train:
    input:
        tuples="results/policy/tuples.parquet",
        clid="results/clid/model.pt",
    output:
        model="results/policy/model.pt",
        log_csv="results/policy/train_log.csv",
        summary="results/policy/train_summary.json",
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
        "lightning-pipe policy-train --tuples {input.tuples} --clid {input.clid} "
        "--output {output.model} --log-csv {output.log_csv} --summary {output.summary} "
        "--params {params.stage:q} --threads {threads} > {log} 2>&1"


rule policy_export:
    input:
        "results/policy/model.pt",
    output:
        onnx="results/policy/ilc.onnx",
        summary="results/policy/onnx_summary.json",
    params:
        stage=as_json_arg(policy_params()),
        code=code_version("policy"),
    log:
        "logs/policy/export.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe export-onnx --model {input} --output {output.onnx} "
        "--summary {output.summary} --params {params.stage:q} > {log} 2>&1"


rule policy_replay:
    input:
        model="results/policy/model.pt",
        decomposition="results/relit/{seq}.parquet",
    output:
        "results/schedules/{seq}/ilc.parquet",
    params:
        stage=as_json_arg(policy_params()),
        code=code_version("policy"),
    log:
        "logs/policy/replay/{seq}.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe rollout --model {input.model} --decomposition {input.decomposition} "
        "--output {output} --params {params.stage:q} > {log} 2>&1"


rule policy_evaluate:
    input:
        policy="results/schedules/{seq}/ilc.parquet",
        oracle="results/schedules/{seq}/oracle.parquet",
        scores="results/scores/{seq}.npz",
        weights=oracle_weights_file(),
    output:
        "results/policy/eval/{seq}.json",
    params:
        power=as_json(config["power"]),
        stage=as_json_arg(policy_params()),
        code=code_version("policy"),
    log:
        "logs/policy/eval/{seq}.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe policy-evaluate --policy-schedule {input.policy} "
        "--oracle-schedule {input.oracle} --scores {input.scores} --weights {input.weights} "
        "--power {params.power:q} --output {output} --params {params.stage:q} > {log} 2>&1"


rule online_run:
    input:
        model=lambda wc: "results/policy/model.pt" if wc.cond == "ilc" else [],
    output:
        bag="results/online/{run}/{cond}.mcap",
        trace="results/online/{run}/{cond}_levels.csv",
        insets="results/online/{run}/{cond}_insets.npz",
        summary="results/online/{run}/{cond}_summary.json",
    params:
        controller=lambda wc: (
            "--model results/policy/model.pt"
            if wc.cond == "ilc"
            else f"--fixed-level {int(wc.cond[5:]) / 100}"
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
        "lightning-pipe rollout-online {params.controller} --scenario {params.scenario} "
        "--seed {params.seed} --sim-params {params.sim:q} --output {output.bag} "
        "--trace {output.trace} --insets {output.insets} --summary {output.summary} "
        "--power {params.power:q} --params {params.stage:q} > {log} 2>&1"


use rule ingest_sequence as ingest_online with:
    input:
        bag="results/online/{run}/{cond}.mcap",
    output:
        frames="results/online/{run}/{cond}.parquet",
        gt="results/online/{run}/{cond}.tum",
    params:
        stage=as_json_arg(lambda wc: online_ingest_params()),
        code=code_version("ingest"),
    log:
        "logs/online/{run}/{cond}_ingest.log",
    benchmark:
        "benchmarks/online/{run}/{cond}_ingest.tsv"


use rule slam_real as slam_online with:
    input:
        frames="results/online/{run}/{cond}.parquet",
        vocab=vocabulary_file(),
    output:
        directory("results/slam/online/{run}/{cond}/run{r,\\d+}"),
    log:
        "logs/slam/online/{run}/{cond}/run{r}.log",
    benchmark:
        "benchmarks/slam/online/{run}/{cond}/run{r}.tsv"


use rule evaluate_condition as evaluate_online with:
    input:
        runs=lambda wc: [
            f"results/slam/online/{wc.run}/{wc.cond}/run{r}" for r in range(config["slam"]["repeats"])
        ],
        gt="results/online/{run}/{cond}.tum",
        levels="results/online/{run}/{cond}.parquet",
    output:
        "results/eval/online/{run}/{cond}.json",
    log:
        "logs/eval/online/{run}/{cond}.log",


rule online_figure:
    input:
        traces=expand("results/online/{{run}}/{cond}_levels.csv", cond=ONLINE_CONDITIONS),
        insets="results/online/{run}/ilc_insets.npz",
    output:
        report("results/figures/ilc_{run}.png", caption="../report/ilc.rst", category="ILC"),
    params:
        traces=lambda wc: " ".join(
            f"--trace {c}=results/online/{wc.run}/{c}_levels.csv" for c in ONLINE_CONDITIONS
        ),
        code=code_version("policy"),
    log:
        "logs/figures/ilc_{run}.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe policy-figure {params.traces} --insets {input.insets} "
        "--title {wildcards.run} --output {output} > {log} 2>&1"
