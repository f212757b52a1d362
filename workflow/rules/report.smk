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
    benchmark:
        "benchmarks/report/tables.tsv"
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe tables --eval-dir {params.eval_dir:q} --sequences {params.sequences:q} "
        "--roles {params.roles:q} --conditions {params.conditions:q} {params.ilc} "
        "--online-eval-dir {params.online_eval_dir:q} --online-runs {params.online:q} "
        "--include {input.include:q} --policy-evals {input.policy_evals:q} "
        "--out-dir {output:q} > {log:q} 2>&1"


rule clid_learning_curve:
    input:
        pretrain=rules.clid_pretrain.output.log_csv,
        finetune=rules.clid_finetune.output.log_csv,
    output:
        tables=multiext(PATHS.clid_curve, *TABLE_FORMATS),
        figure=report(
            PATHS.clid_curve_figure,
            caption="../report/clid_learning_curve.rst",
            category="CLID relighting",
        ),
    params:
        stem=lambda wc, output: os.path.splitext(output.tables[0])[0],
        code=code_version("report"),
    log:
        "logs/report/clid_learning_curve.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe learning-curve --pretrain-log {input.pretrain:q} "
        "--finetune-log {input.finetune:q} --out {params.stem:q} --figure {output.figure:q} "
        "> {log:q} 2>&1"


rule figures:
    input:
        figure_inputs(),
