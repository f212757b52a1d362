# Ingest: raw captures (MCAP bags, DNG stills, MIT-layout EXRs) -> linear frame tables.


rule ingest_sequence:
    input:
        bag=recording_path,
    output:
        frames=PATHS.frames,
        gt=PATHS.gt,
    params:
        stage=as_json_arg(lambda wc: ingest_params(wc.seq, wc.rec)),
        code=code_version("ingest"),
    log:
        "logs/ingest/{seq}/{rec}.log",
    benchmark:
        "benchmarks/ingest/{seq}/{rec}.tsv"
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe ingest-sequence --bag {input.bag:q} --out {output.frames:q} "
        "--gt-tum {output.gt:q} --params {params.stage:q} > {log:q} 2>&1"


rule ingest_static:
    input:
        static_root(),
    output:
        PATHS.static,
    params:
        code=code_version("ingest"),
    log:
        "logs/ingest/static.log",
    benchmark:
        "benchmarks/ingest/static.tsv"
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe ingest-static --root {input:q} --out {output:q} > {log:q} 2>&1"


rule ingest_mit:
    input:
        mit_root(),
    output:
        PATHS.mit,
    params:
        stage=as_json_arg(
            {
                "mip": config["mit"]["mip"],
                "height": config["mit"]["height"],
                "width": config["mit"]["width"],
                "max_scenes": config["mit"]["scenes"],
            }
        ),
        code=code_version("ingest"),
    log:
        "logs/ingest/mit.log",
    benchmark:
        "benchmarks/ingest/mit.tsv"
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe ingest-mit --root {input:q} --out {output:q} --params {params.stage:q} "
        "> {log:q} 2>&1"
