# The time budget of the run: Snakemake's benchmark files (benchmarks/<stage>/...) summed by
# stage (wall s, CPU s, peak RSS, job count). It needs every other job done, so its input is
# the main job's targets; it is a target of its own (`snakemake --cores 2 budget`), not of
# `all`, so the tables never wait on it. Benchmark files of earlier runs that are still on
# disk count too (the budget is of what benchmarks/ holds).


rule budget:
    input:
        all_targets(),
    output:
        multiext(PATHS.budget, *TABLE_FORMATS),
    params:
        stem=lambda wc, output: output[0].removesuffix(".csv"),
        code=code_version("report"),
    log:
        "logs/report/budget.log",
    threads: 1
    resources:
        mem_mb=500,
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe budget --benchmarks benchmarks --out {params.stem:q} "
        "> {log:q} 2>&1"
