# The paper's tables (results/tables) and figures (results/figures).


rule tables:
    input:
        unpack(table_inputs),
    output:
        directory("results/tables"),
    params:
        sequences=" ".join(SEQUENCES),
        roles=as_json({s: config["sequences"][s]["role"] for s in SEQUENCES}),
        conditions=lambda wc: " ".join(all_conditions()),
        ilc="--with-ilc" if config["policy"]["enabled"] else "",
        online=" ".join(ONLINE_RUNS),
        code=code_version("report"),
    log:
        "logs/report/tables.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe tables --eval-dir results/eval --sequences {params.sequences} "
        "--roles {params.roles:q} --conditions {params.conditions} {params.ilc} "
        "--online-eval-dir results/eval/online --online-runs {params.online} "
        "--include {input.include} --out-dir {output} > {log} 2>&1"


rule figures:
    input:
        figure_inputs(),
