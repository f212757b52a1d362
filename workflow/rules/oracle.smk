# The oracle (optimal intensity schedule) and the baseline schedules it is compared with.


rule oracle:
    input:
        scores="results/scores/{seq}.npz",
        decomposition="results/relit/{seq}.parquet",
        weights=oracle_weights_file(),
    output:
        "results/schedules/{seq}/oracle.parquet",
    params:
        stage=as_json_arg(oracle_params()),
        code=code_version("oracle"),
    log:
        "logs/oracle/{seq}.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe oracle --scores {input.scores} --decomposition {input.decomposition} "
        "--weights {input.weights} --out {output} --params {params.stage:q} > {log} 2>&1"


rule schedule_constant:
    input:
        decomposition="results/relit/{seq}.parquet",
    output:
        "results/schedules/{seq}/const{percent,\\d{3}}.parquet",
    params:
        stage=as_json_arg(oracle_params()),
        code=code_version("oracle"),
    log:
        "logs/schedules/{seq}/const{percent}.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe schedule-constant --decomposition {input.decomposition} "
        "--name const{wildcards.percent} --out {output} --params {params.stage:q} > {log} 2>&1"


rule schedule_feedback:
    input:
        decomposition="results/relit/{seq}.parquet",
    output:
        "results/schedules/{seq}/feedback.parquet",
    params:
        stage=as_json_arg(oracle_params()),
        code=code_version("oracle"),
    log:
        "logs/schedules/{seq}/feedback.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe schedule-feedback --decomposition {input.decomposition} "
        "--out {output} --params {params.stage:q} > {log} 2>&1"


rule oracle_figure:
    input:
        schedule="results/schedules/{seq}/oracle.parquet",
        decomposition="results/relit/{seq}.parquet",
    output:
        report("results/figures/oracle_{seq}.png", caption="../report/oracle.rst", category="Oracle"),
    params:
        stage=as_json_arg(oracle_params()),
        code=code_version("oracle"),
    log:
        "logs/figures/oracle_{seq}.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe schedule-figure --schedule {input.schedule} "
        "--decomposition {input.decomposition} --out {output} --title {wildcards.seq} "
        "--params {params.stage:q} > {log} 2>&1"
