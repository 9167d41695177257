# Cluster profile for snakemake-executor-plugin-slurm (pip install -e ".[cluster]"):
#
#   snakemake --profile profiles/slurm                       # every study as a SLURM job
#   snakemake --profile profiles/slurm -n                    # dry run: the jobs and their resources
#
# Resources live here, not in the rules: each study is a small single-threaded job (a few seconds
# and ~1 GB at the paper's settings); raise them for long horizons or dense sweeps with
# --set-resources RULE:mem_mb=... or a copy of this file.  Set your partition and account with
# --default-resources slurm_partition=... slurm_account=... (or edit below).
executor: slurm
jobs: 50
latency-wait: 60
rerun-incomplete: true
default-resources:
  runtime: 10            # minutes
  mem_mb: 2000
  cpus_per_task: 1
set-resources:
  claims:
    runtime: 20
    mem_mb: 3000
  # Monte Carlo: the shards are the cluster's work (about 20 s per 1e6 samples on one core); the
  # merge holds every sample in memory (~0.25 GB per 1e6) and ranks the first 1e6 for sensitivities
  monte_carlo_shard:
    runtime: 30
    mem_mb: 4000
  monte_carlo:
    runtime: 60
    mem_mb: 32000
