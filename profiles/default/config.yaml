# Workflow profile, loaded automatically by `snakemake` in this directory.
# Jobs run as threads of the Snakemake process: the numerical imports (~3 s) happen once instead
# of once per job.  Studies draw figures through matplotlib's object API (no pyplot state), so
# threads are safe.
cores: 2
force-use-threads: true
# After an interruption (Ctrl-C, SIGTERM), the same command completes the run: outputs that
# Snakemake marked incomplete are rebuilt instead of stopping with IncompleteFilesException.
rerun-incomplete: true
