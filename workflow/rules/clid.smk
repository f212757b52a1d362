# CLID relighting: pre-train on MIT-layout pairs, fine-tune on static scenes, decompose every
# frame of every sequence, and measure relighting fidelity (Table I, sequence check, Fig. 2).


rule clid_pretrain:
    input:
        mit=PATHS.mit,
    output:
        model=PATHS.clid_pretrained,
        log_csv=PATHS.clid_pretrain_log,
    params:
        stage=as_json_arg(clid_pretrain_params()),
        code=code_version("clid"),
    log:
        "logs/clid/pretrain.log",
    benchmark:
        "benchmarks/clid/pretrain.tsv"
    threads: 2
    resources:
        gpu=CLID_GPUS,
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe clid-train --mit {input.mit:q} --out {output.model:q} "
        "--log-csv {output.log_csv:q} --params {params.stage:q} --threads {threads} > {log:q} 2>&1"


rule clid_finetune:
    input:
        static=PATHS.static,
        init=rules.clid_pretrain.output.model,
    output:
        model=PATHS.clid_model,
        log_csv=PATHS.clid_finetune_log,
    params:
        stage=as_json_arg(clid_finetune_params()),
        code=code_version("clid"),
    log:
        "logs/clid/finetune.log",
    benchmark:
        "benchmarks/clid/finetune.tsv"
    threads: 2
    resources:
        gpu=CLID_GPUS,
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe clid-train --static {input.static:q} --init {input.init:q} "
        "--out {output.model:q} --log-csv {output.log_csv:q} --params {params.stage:q} "
        "--threads {threads} > {log:q} 2>&1"


rule relight:
    input:
        model=rules.clid_finetune.output.model,
        frames=fill(PATHS.frames, rec="capture"),
    output:
        PATHS.relit,
    params:
        stage=as_json_arg(clid_relight_params()),
        code=code_version("clid"),
    log:
        "logs/relight/{seq}.log",
    benchmark:
        "benchmarks/relight/{seq}.tsv"
    threads: 1
    resources:
        gpu=CLID_GPUS,
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe relight --model {input.model:q} --frames {input.frames:q} --out {output:q} "
        "--params {params.stage:q} --threads {threads} > {log:q} 2>&1"


rule relight_eval:
    input:
        unpack(relight_eval_inputs),
    output:
        tables=multiext(PATHS.relighting_table, *TABLE_FORMATS),
        sequences=multiext(PATHS.relighting_sequences_table, *TABLE_FORMATS),
        consistency=multiext(PATHS.relighting_consistency_table, *TABLE_FORMATS),
        pairs=f"{PATHS.relighting_dir}/relighting_pairs.csv",
        figure=report(
            PATHS.relighting_figure,
            caption="../report/relighting.rst",
            category="CLID relighting",
        ),
    params:
        sequences=relight_eval_sequence_args,
        out_dir=lambda wc, output: os.path.dirname(output.pairs),
        stage=as_json_arg(clid_params()),
        code=code_version("clid"),
    log:
        "logs/relight/eval.log",
    benchmark:
        "benchmarks/relight/eval.tsv"
    threads: 1
    resources:
        gpu=CLID_GPUS,
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe relight-eval --model {input.model:q} --static {input.static:q} "
        "{params.sequences} --out-dir {params.out_dir:q} --figure {output.figure:q} "
        "--params {params.stage:q} > {log:q} 2>&1"


# Table I's comparison of CLID configurations (config clid_variants, e.g. the paper-literal
# model): each variant is pre-trained (unless it changes nothing pre-training reads),
# fine-tuned and scored on the same stills and held-out split as the default. A target of
# its own (`snakemake --cores 2 clid_variants`), not of the main job: each variant costs a
# CLID training. Their benchmarks form a stage of their own in the time budget.
rule clid_variant_pretrain:
    input:
        mit=PATHS.mit,
    output:
        model=PATHS.clid_variant_pretrained,
        log_csv=PATHS.clid_variant_pretrain_log,
    params:
        stage=as_json_arg(clid_variant_pretrain_params),
        code=code_version("clid"),
    log:
        "logs/clid/variants/{variant}/pretrain.log",
    benchmark:
        "benchmarks/clid_variants/{variant}/pretrain.tsv"
    threads: 2
    resources:
        gpu=CLID_GPUS,
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe clid-train --mit {input.mit:q} --out {output.model:q} "
        "--log-csv {output.log_csv:q} --params {params.stage:q} --threads {threads} > {log:q} 2>&1"


rule clid_variant_finetune:
    input:
        static=PATHS.static,
        init=clid_variant_init,
    output:
        model=PATHS.clid_variant_model,
        log_csv=PATHS.clid_variant_finetune_log,
    params:
        stage=as_json_arg(clid_variant_finetune_params),
        code=code_version("clid"),
    log:
        "logs/clid/variants/{variant}/finetune.log",
    benchmark:
        "benchmarks/clid_variants/{variant}/finetune.tsv"
    threads: 2
    resources:
        gpu=CLID_GPUS,
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe clid-train --static {input.static:q} --init {input.init:q} "
        "--out {output.model:q} --log-csv {output.log_csv:q} --params {params.stage:q} "
        "--threads {threads} > {log:q} 2>&1"


rule relight_eval_variant:
    input:
        model=rules.clid_variant_finetune.output.model,
        static=PATHS.static,
    output:
        tables=multiext(f"{PATHS.clid_variant_dir}/relighting", *TABLE_FORMATS),
        consistency=multiext(f"{PATHS.clid_variant_dir}/relighting_consistency", *TABLE_FORMATS),
        sequences=multiext(f"{PATHS.clid_variant_dir}/relighting_sequences", *TABLE_FORMATS),
        pairs=f"{PATHS.clid_variant_dir}/relighting_pairs.csv",
    params:
        out_dir=lambda wc, output: os.path.dirname(output.pairs),
        stage=as_json_arg(clid_variant_params),
        code=code_version("clid"),
    log:
        "logs/relight/variants/{variant}/eval.log",
    benchmark:
        "benchmarks/clid_variants/{variant}/eval.tsv"
    threads: 1
    resources:
        gpu=CLID_GPUS,
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe relight-eval --model {input.model:q} --static {input.static:q} "
        "--out-dir {params.out_dir:q} --params {params.stage:q} > {log:q} 2>&1"


rule clid_variants:
    input:
        **clid_variant_tables(),
    output:
        multiext(PATHS.clid_variant_table, *TABLE_FORMATS),
    params:
        tables=lambda wc, input: shell_words(f"{name}={path}" for name, path in input.items()),
        stem=lambda wc, output: output[0].removesuffix(".csv"),
        code=code_version("clid"),
    log:
        "logs/relight/variants/table.log",
    benchmark:
        "benchmarks/clid_variants/table.tsv"
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe relighting-models --tables {params.tables} --out {params.stem:q} "
        "> {log:q} 2>&1"
