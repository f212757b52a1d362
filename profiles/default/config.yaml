# The workflow profile Snakemake reads on every run of this workflow (`profiles/default/`;
# `--workflow-profile none` turns it off). Settings here are about the workflow, not about
# where it runs (that is a `--profile`, e.g. profiles/slurm).
#
# The greedy job selector instead of the default ILP one. The DAG has hundreds of short SLAM
# jobs (about 7 s each); measured on the default config with 51 of them forced to rerun
# (tunnel_in's relit SLAM runs and their renders, 2 cores), the Snakemake process itself
# used 0.31 CPU-s per job with ILP and 0.21 with greedy, at the same wall time (204 s, 201 s).
# py-spy put a fifth of the ILP run's time in the ILP selector, most of it in the input-size
# stat of every candidate job. On 2 cores that CPU comes out of the SLAM runs' share.
scheduler: greedy
