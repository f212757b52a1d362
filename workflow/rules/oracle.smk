# The oracle (optimal intensity schedule) and the baseline schedules it is compared with.


rule oracle:
    input:
        scores=PATHS.scores,
        decomposition=PATHS.relit,
        weights=oracle_weights_file(),
    output:
        fill(PATHS.schedule, sched="oracle"),
    params:
        stage=as_json_arg(oracle_params()),
        code=code_version("oracle"),
    log:
        "logs/oracle/{seq}.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe oracle --scores {input.scores:q} --decomposition {input.decomposition:q} "
        "--weights {input.weights:q} --out {output:q} --params {params.stage:q} > {log:q} 2>&1"


rule schedule_constant:
    input:
        decomposition=PATHS.relit,
    output:
        fill(PATHS.schedule, sched="const{percent,\\d{3}}"),
    params:
        stage=as_json_arg(oracle_params()),
        code=code_version("oracle"),
    log:
        "logs/schedules/{seq}/const{percent}.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe schedule-constant --decomposition {input.decomposition:q} "
        "--name const{wildcards.percent:q} --out {output:q} --params {params.stage:q} "
        "> {log:q} 2>&1"


rule schedule_feedback:
    input:
        decomposition=PATHS.relit,
    output:
        fill(PATHS.schedule, sched="feedback"),
    params:
        stage=as_json_arg(oracle_params()),
        code=code_version("oracle"),
    log:
        "logs/schedules/{seq}/feedback.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe schedule-feedback --decomposition {input.decomposition:q} "
        "--out {output:q} --params {params.stage:q} > {log:q} 2>&1"


rule oracle_figure:
    input:
        schedule=rules.oracle.output[0],
        decomposition=PATHS.relit,
    output:
        report(PATHS.oracle_figure, caption="../report/oracle.rst", category="Oracle"),
    params:
        stage=as_json_arg(oracle_params()),
        code=code_version("oracle"),
    log:
        "logs/figures/oracle_{seq}.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe schedule-figure --schedule {input.schedule:q} "
        "--decomposition {input.decomposition:q} --out {output:q} --title {wildcards.seq:q} "
        "--params {params.stage:q} > {log:q} 2>&1"
