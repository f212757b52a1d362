# The workflow profile Snakemake reads on every run of this workflow (`profiles/default/`;
# `--workflow-profile none` turns it off). Settings here are about the workflow, not about
# where it runs (that is a `--profile`, e.g. profiles/slurm). Both settings below only cut
# the CPU the Snakemake process itself spends; which jobs run, and their outputs, are the
# same. Measured with bench/bench_scheduler.py (docs/performance.md).
#
# The greedy job selector instead of the default ILP one: ILP weighs every ready job's input
# size (a stat of every input file) each time it selects.
scheduler: greedy
# Snakemake 9 wakes its main loop one timespan after every pass, and every finished job adds
# a wake-up that never goes away, so with the default 100/1s the loop ran (jobs finished)
# times a second, each pass re-evaluating every ready job: the 07d298c main job's Snakemake
# process used 13-14 % of a core in its first 25 minutes and about 50 % from the 40th to the
# 85th, 2047 CPU-s in all (of a 94.6-minute job on 2 cores). A 10 s
# timespan makes that ten times rarer; the cost is up to 10 s at exit (Snakemake waits for its
# last timer). The limit itself (1000 jobs per 10 s) is never reached on a workstation.
# With both settings the e3f07bb main job's Snakemake process used about 357 CPU-s (the job:
# 68.0 min wall, against 94.6 min at 07d298c; docs/performance.md).
max-jobs-per-timespan: "1000/10s"
