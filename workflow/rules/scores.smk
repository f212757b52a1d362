# Image-utility D[t, k] and matching-score M[t, k, l] caches, in chunks of frames.


rule score_chunk:
    input:
        decomposition=PATHS.relit,
        weights=score_weight_files(),
    output:
        temp(PATHS.score_chunk),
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
        "lightning-pipe scores --decomposition {input.decomposition:q} --out {output:q} "
        "--chunk {wildcards.chunk:q} --chunks {params.chunks:q} --params {params.stage:q} "
        "> {log:q} 2>&1"


rule score_merge:
    input:
        chunks=lambda wc: [
            fill(PATHS.score_chunk, seq=wc.seq, chunk=i) for i in range(config["scores"]["chunks"])
        ],
        decomposition=PATHS.relit,
    output:
        PATHS.scores,
    params:
        code=code_version("scores"),
    log:
        "logs/scores/{seq}/merge.log",
    benchmark:
        "benchmarks/scores/{seq}/merge.tsv"
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe scores-merge --inputs {input.chunks:q} --out {output:q} "
        "--decomposition {input.decomposition:q} > {log:q} 2>&1"
