# Workflow profile, loaded automatically by `snakemake` in this directory.
# Jobs run as threads of the Snakemake process: the numerical imports (~3 s) happen once instead
# of once per job.  Studies draw figures through matplotlib's object API (no pyplot state), so
# threads are safe.
cores: 2
force-use-threads: true
