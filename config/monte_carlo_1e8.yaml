# 1e8 Monte Carlo samples in 400 shards of 250 000 (about 5 s each on one core), for a cluster:
#
#   snakemake monte_carlo --profile profiles/slurm \
#       --configfile config/paper.yaml config/monte_carlo_1e8.yaml --config results=results/mc_1e8
#
# (Snakemake merges the two files; every other setting stays the paper's.)  The merged tables are
# the same bytes whatever the shard count; tables/monte_carlo_samples.csv keeps the first 1e6 samples.
studies:
  monte_carlo:
    samples: 100000000
    shards: 400
