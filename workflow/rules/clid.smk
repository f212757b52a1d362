# CLID relighting: pre-train on MIT-layout pairs, fine-tune on static scenes, decompose every
# frame of every sequence, and measure relighting fidelity (Table I, sequence check, Fig. 2).


rule clid_pretrain:
    input:
        mit="results/ingest/mit.parquet",
    output:
        model="results/clid/pretrained.pt",
        log_csv="results/clid/pretrain_log.csv",
    params:
        stage=as_json_arg(clid_params()),
        code=code_version("clid"),
    log:
        "logs/clid/pretrain.log",
    benchmark:
        "benchmarks/clid/pretrain.tsv"
    threads: 2
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe clid-train --mit {input.mit} --out {output.model} "
        "--log-csv {output.log_csv} --params {params.stage:q} --threads {threads} > {log} 2>&1"


rule clid_finetune:
    input:
        static="results/ingest/static.parquet",
        init="results/clid/pretrained.pt",
    output:
        model="results/clid/model.pt",
        log_csv="results/clid/finetune_log.csv",
    params:
        stage=as_json_arg(clid_params()),
        code=code_version("clid"),
    log:
        "logs/clid/finetune.log",
    benchmark:
        "benchmarks/clid/finetune.tsv"
    threads: 2
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe clid-train --static {input.static} --init {input.init} "
        "--out {output.model} --log-csv {output.log_csv} --params {params.stage:q} "
        "--threads {threads} > {log} 2>&1"


rule relight:
    input:
        model="results/clid/model.pt",
        frames="results/frames/{seq}/capture.parquet",
    output:
        "results/relit/{seq}.parquet",
    params:
        stage=as_json_arg(clid_params()),
        code=code_version("clid"),
    log:
        "logs/relight/{seq}.log",
    benchmark:
        "benchmarks/relight/{seq}.tsv"
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe relight --model {input.model} --frames {input.frames} --out {output} "
        "--params {params.stage:q} --threads {threads} > {log} 2>&1"


rule relight_eval:
    input:
        unpack(relight_eval_inputs),
    output:
        tables=multiext("results/eval/relighting/relighting", ".csv", ".md", ".tex"),
        sequences=multiext("results/eval/relighting/relighting_sequences", ".csv", ".md", ".tex"),
        consistency=multiext("results/eval/relighting/relighting_consistency", ".csv", ".md",
                             ".tex"),
        figure=report(
            "results/figures/relighting.png",
            caption="../report/relighting.rst",
            category="CLID relighting",
        ),
    params:
        sequences=relight_eval_sequence_args,
        stage=as_json_arg(clid_params()),
        code=code_version("clid"),
    log:
        "logs/relight/eval.log",
    benchmark:
        "benchmarks/relight/eval.tsv"
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe relight-eval --model {input.model} --static {input.static} "
        "{params.sequences} --out-dir results/eval/relighting --figure {output.figure} "
        "--params {params.stage:q} > {log} 2>&1"
