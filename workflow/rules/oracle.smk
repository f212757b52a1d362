# The oracle (optimal intensity schedule) and the baseline schedules it is compared with.


rule oracle_calibration:
    input:
        scores=[f"results/scores/{s}.npz" for s in TRAIN_SEQUENCES],
    output:
        "results/oracle/calibration.json",
    params:
        sequences=lambda wc, input: " ".join(
            f"--sequence {shlex.quote(s + '=' + p)}"
            for s, p in zip(TRAIN_SEQUENCES, input.scores)),
        stage=as_json_arg(oracle_params()),
        code=code_version("oracle", "schedules.py"),
    log:
        "logs/oracle/calibration.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe oracle-calibrate {params.sequences} --out {output} "
        "--params {params.stage:q} > {log} 2>&1"


rule oracle:
    input:
        scores="results/scores/{seq}.npz",
        decomposition="results/relit/{seq}.parquet",
        weights=oracle_weights_file(),
        calibration="results/oracle/calibration.json",
    output:
        "results/schedules/{seq}/oracle.parquet",
    params:
        stage=as_json_arg(oracle_params()),
        code=code_version("oracle", "schedules.py"),
    log:
        "logs/oracle/{seq}.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe oracle --scores {input.scores} --decomposition {input.decomposition} "
        "--weights {input.weights} --calibration {input.calibration} --sequence {wildcards.seq} "
        "--out {output} --params {params.stage:q} > {log} 2>&1"


rule energy_terms:
    input:
        scores=expand("results/scores/{seq}.npz", seq=SEQUENCES),
        oracle=expand("results/schedules/{seq}/oracle.parquet", seq=SEQUENCES),
        calibration="results/oracle/calibration.json",
    output:
        multiext("results/eval/energy/energy_terms", ".csv", ".md", ".tex"),
    params:
        sequences=lambda wc, input: " ".join(
            f"--sequence {shlex.quote(s + '=' + a + ',' + b)}"
            for s, a, b in zip(SEQUENCES, input.scores, input.oracle)),
        roles=" ".join(shlex.quote(f"{s}={config['sequences'][s]['role']}") for s in SEQUENCES),
        stage=as_json_arg(oracle_params()),
        code=code_version("oracle", "schedules.py"),
    log:
        "logs/oracle/energy_terms.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe energy-terms {params.sequences} --roles {params.roles} "
        "--calibration {input.calibration} --out-stem results/eval/energy/energy_terms "
        "--params {params.stage:q} "
        "> {log} 2>&1"


rule schedule_constant:
    input:
        decomposition="results/relit/{seq}.parquet",
    output:
        "results/schedules/{seq}/const{percent,\\d{3}}.parquet",
    params:
        stage=as_json_arg(oracle_params()),
        code=code_version("oracle", "schedules.py"),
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
        code=code_version("oracle", "schedules.py"),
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
        code=code_version("oracle", "schedules.py"),
    log:
        "logs/figures/oracle_{seq}.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe schedule-figure --schedule {input.schedule} "
        "--decomposition {input.decomposition} --out {output} --title {wildcards.seq} "
        "--params {params.stage:q} > {log} 2>&1"
