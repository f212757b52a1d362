# Image-utility D[t, k] and matching-score M[t, k, l] caches, in chunks of frames.


rule score_chunk:
    input:
        decomposition="results/relit/{seq}.parquet",
    output:
        temp("results/scores/{seq}/chunk{chunk}.npz"),
    params:
        chunks=config["scores"]["chunks"],
        stage=as_json_arg(scores_params()),
        code=code_version("scores"),
    log:
        "logs/scores/{seq}/chunk{chunk}.log",
    benchmark:
        "benchmarks/scores/{seq}/chunk{chunk}.tsv"
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe scores --decomposition {input.decomposition} --out {output} "
        "--chunk {wildcards.chunk} --chunks {params.chunks} --params {params.stage:q} "
        "> {log} 2>&1"


rule score_merge:
    input:
        chunks=lambda wc: [
            f"results/scores/{wc.seq}/chunk{i}.npz" for i in range(config["scores"]["chunks"])
        ],
        decomposition="results/relit/{seq}.parquet",
    output:
        "results/scores/{seq}.npz",
    params:
        code=code_version("scores"),
    log:
        "logs/scores/{seq}/merge.log",
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe scores-merge --inputs {input.chunks} --out {output} "
        "--decomposition {input.decomposition} > {log} 2>&1"
