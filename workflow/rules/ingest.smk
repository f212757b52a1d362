# Ingest: raw captures (MCAP bags, DNG stills, MIT-layout EXRs) -> linear frame tables.


rule ingest_sequence:
    input:
        bag=recording_path,
    output:
        frames="results/frames/{seq}/{rec}.parquet",
        gt="results/frames/{seq}/{rec}.tum",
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
        "lightning-pipe ingest-sequence --bag {input.bag} --out {output.frames} "
        "--gt-tum {output.gt} --params {params.stage:q} > {log} 2>&1"


rule ingest_static:
    input:
        static_root(),
    output:
        "results/ingest/static.parquet",
    params:
        code=code_version("ingest"),
    log:
        "logs/ingest/static.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe ingest-static --root {input} --out {output} > {log} 2>&1"


rule ingest_mit:
    input:
        mit_root(),
    output:
        "results/ingest/mit.parquet",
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
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe ingest-mit --root {input} --out {output} --params {params.stage:q} "
        "> {log} 2>&1"
