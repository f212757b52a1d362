# The time budget of the run: Snakemake's benchmark files (benchmarks/<stage>/...) summed by
# stage (wall s, CPU s, peak RSS, job count). It needs every other job done, so its input is
# the main job's targets; it is a target of its own (`snakemake --cores 2 budget`), not of
# `all`, so the tables never wait on it. Benchmark files of earlier runs that are still on
# disk count too (the budget is of what benchmarks/ holds).


rule budget:
    input:
        all_targets(),
    output:
        csv="results/budget/time_budget.csv",
        md="results/budget/time_budget.md",
        tex="results/budget/time_budget.tex",
    params:
        stem=lambda wc, output: output.csv.removesuffix(".csv"),
        code=code_version("report"),
    log:
        "logs/report/budget.log",
    threads: 1
    resources:
        mem_mb=500,
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe budget --benchmarks benchmarks --out {params.stem} > {log} 2>&1"
