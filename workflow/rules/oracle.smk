# The oracle (optimal intensity schedule) and the baseline schedules it is compared with.


# The energy terms' ranges come from the training caches; the tracking risk's curve from
# the training sequences' constant-level SLAM runs (the level sweep, which needs no oracle).
rule oracle_calibration:
    input:
        scores=[fill(PATHS.scores, seq=s) for s in TRAIN_SEQUENCES],
        sweep=[run for _, _, run in tracking_risk_runs()],
        trust=[run for *_, run in relit_trust_runs()],
    output:
        PATHS.calibration,
    params:
        sequences=lambda wc, input: [
            w for s, p in zip(TRAIN_SEQUENCES, input.scores, strict=True)
            for w in ("--sequence", f"{s}={p}")],
        sweep=lambda wc, input: [
            w for (s, k, _), p in zip(tracking_risk_runs(), input.sweep, strict=True)
            for w in ("--sweep-run", s, f"{k}", p)],
        trust=lambda wc, input: [
            w for (s, k, source, _), p in zip(relit_trust_runs(), input.trust, strict=True)
            for w in ("--trust-run", s, f"{k}", source, p)],
        capture_level=config["recording"]["capture_level"],
        min_run=config["evaluation"]["min_run"],  # frames count as tracked as evaluation counts them
        stage=as_json_arg(oracle_solver_params()),
        code=code_version("oracle"),
    log:
        "logs/oracle/calibration.log",
    benchmark:
        "benchmarks/oracle/calibration.tsv"
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe oracle-calibrate {params.sequences:q} {params.sweep:q} {params.trust:q} "
        "--capture-level {params.capture_level:q} --min-run {params.min_run:q} "
        "--out {output:q} --params {params.stage:q} > {log:q} 2>&1"


rule oracle:
    input:
        scores=PATHS.scores,
        decomposition=PATHS.relit,
        weights=oracle_weights_file(),
        calibration=rules.oracle_calibration.output,
    output:
        fill(PATHS.schedule, sched="oracle"),
    params:
        stage=as_json_arg(oracle_solver_params()),
        code=code_version("oracle"),
    log:
        "logs/oracle/{seq}.log",
    benchmark:
        "benchmarks/oracle/schedule/{seq}.tsv"
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe oracle --scores {input.scores:q} --decomposition {input.decomposition:q} "
        "--weights {input.weights:q} --calibration {input.calibration:q} "
        "--sequence {wildcards.seq:q} --out {output:q} --params {params.stage:q} > {log:q} 2>&1"


rule energy_terms:
    input:
        scores=expand(PATHS.scores, seq=SEQUENCES),
        oracle=expand(fill(PATHS.schedule, sched="oracle"), seq=SEQUENCES),
        calibration=rules.oracle_calibration.output,
    output:
        multiext(PATHS.energy_terms, *TABLE_FORMATS),
    params:
        sequences=lambda wc, input: [
            w for s, a, b in zip(SEQUENCES, input.scores, input.oracle, strict=True)
            for w in ("--sequence", f"{s}={a},{b}")],
        roles=[f"{s}={config['sequences'][s]['role']}" for s in SEQUENCES],
        stem=lambda wc, output: output[0].removesuffix(".csv"),
        stage=as_json_arg(oracle_solver_params()),
        code=code_version("oracle"),
    log:
        "logs/oracle/energy_terms.log",
    benchmark:
        "benchmarks/oracle/energy_terms.tsv"
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe energy-terms {params.sequences:q} --roles {params.roles:q} "
        "--calibration {input.calibration:q} --out-stem {params.stem:q} "
        "--params {params.stage:q} > {log:q} 2>&1"


rule schedule_constant:
    input:
        decomposition=PATHS.relit,
    output:
        fill(PATHS.schedule, sched="const{percent,\\d{3}}"),
    params:
        stage=as_json_arg(baseline_schedule_params("levels")),
        code=code_version(BASELINES_CODE),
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
        stage=as_json_arg(baseline_schedule_params("levels", "feedback", "seed")),
        code=code_version(BASELINES_CODE),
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
