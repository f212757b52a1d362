# Snakemake 9 profile for snakemake-executor-plugin-slurm 2.8.0 (optional extra `slurm`):
#   snakemake --profile profiles/slurm [--configfile ...]
# Every job that is not a local rule (workflow/rules/common.smk `localrules:`) goes through
# sbatch; the controller process stays on the submit node. Needs a file system shared by the
# submit and compute nodes (the results/ tree and the virtualenv). See docs/cluster.md.
executor: slurm
jobs: 50                       # jobs in the queue at once; SLURM decides what runs
latency-wait: 60               # shared file systems show a job's outputs late
retries: 1                     # one resubmission (with attempt=2) after a node failure
rerun-incomplete: true
printshellcmds: true

# Sizes of one job. Where the numbers come from:
#  * mem_mb: max_rss of the default config's benchmark files (benchmarks/**.tsv of the
#    e0d8a16 main job, 2026-12-25, 713 jobs): CLID fine-tuning 1578 MB, pre-training
#    1285 MB, relight-eval 1161 MB, relight 721 MB, tuning worker 699 MB, policy training
#    649 MB, SLAM runs and renders <= 487 MB, score chunks <= 465 MB, everything else
#    <= 412 MB; a limit is about twice the measured peak (1000 MB at least).
#  * runtime (minutes): the default config's run of 2026-12-14 (docs/performance.md: SLAM
#    ~9 s per run, CLID training 776 s for pretrain + finetune, tuning ~150 s per worker,
#    score caches 386 s in all) times >= 5, at least 10 min: a job killed for time costs a
#    resubmission, a generous limit only costs queue priority.
#  * threads are the rules' own (CLID training 2, SLAM runs and tuning `slam.threads`,
#    3 by default; everything else 1).
# Partition and account are left to the cluster's defaults; set them here if yours needs
# them, e.g. `slurm_partition: "cpu"` and `slurm_account: "mylab"`.
default-resources:
  mem_mb: 1000
  runtime: 10
set-resources:
  clid_pretrain: {mem_mb: 2600, runtime: 60}
  clid_finetune: {mem_mb: 3200, runtime: 90}
  relight: {mem_mb: 2000, runtime: 30}
  relight_eval: {mem_mb: 2400, runtime: 30}
  clid_variant_pretrain: {mem_mb: 2600, runtime: 60}    # the same commands as the default's
  clid_variant_finetune: {mem_mb: 3200, runtime: 90}
  relight_eval_variant: {mem_mb: 2400, runtime: 30}
  score_chunk: {mem_mb: 1000, runtime: 30}
  tune_worker: {mem_mb: 1400, runtime: 120}
  tune_best: {mem_mb: 1000, runtime: 60}    # runs SLAM when tuning.recheck.trials > 0
  policy_train: {mem_mb: 1400, runtime: 30}
  simulate_static: {runtime: 30}
  simulate_mit: {runtime: 30}
  ingest_mit: {runtime: 30}
  online_run: {runtime: 20}

# GPUs: CLID training and relighting ask for `gpu` through their rule resources when config
# `clid.device` is `cuda` (0 otherwise, so a CPU-only cluster never waits for a GPU). Name
# the GPU model or partition your cluster needs here, e.g.
#   clid_pretrain: {gpu_model: "a100", slurm_partition: "gpu"}

# Plugin settings (`snakemake --help`, "slurm executor settings"). Status checks: the first
# one 40 s after a submission, then every 40 s or more (the plugin's adaptive default).
slurm-init-seconds-before-status-checks: 40
slurm-keep-successful-logs: false
