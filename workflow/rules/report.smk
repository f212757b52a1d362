# The paper's tables (results/tables) and figures (results/figures).


rule tables:
    input:
        unpack(table_inputs),
    output:
        directory(PATHS.tables),
    params:
        sequences=SEQUENCES,
        roles=as_json({s: config["sequences"][s]["role"] for s in SEQUENCES}),
        conditions=lambda wc: all_conditions(),
        ilc="--with-ilc" if config["policy"]["enabled"] else "",
        eval_dir=PATHS.eval_dir,
        online_eval_dir=PATHS.online_eval_dir,
        online=ONLINE_RUNS,
        code=code_version("report"),
    log:
        "logs/report/tables.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe tables --eval-dir {params.eval_dir:q} --sequences {params.sequences:q} "
        "--roles {params.roles:q} --conditions {params.conditions:q} {params.ilc} "
        "--online-eval-dir {params.online_eval_dir:q} --online-runs {params.online:q} "
        "--include {input.include:q} --policy-evals {input.policy_evals:q} "
        "--out-dir {output:q} > {log:q} 2>&1"


rule figures:
    input:
        figure_inputs(),
