# Workflow profile, loaded automatically by `snakemake` in this directory.
# Jobs run as threads of the Snakemake process; each study's thread hands the study to a worker
# process and waits (studies/output/worker.py).  The workers are forked from a forkserver that
# the Snakefile starts as it is read: it imports numpy/control/matplotlib/pandas/mcap, the model
# and every study once (~3 s), beside Snakemake's own start-up, so no job pays the imports again
# and two studies run on the two cores (threads alone would share one: the studies hold the GIL).
# report_md, manifest and check stay in their threads.  EV_STUDY_WORKERS=0 runs the studies in
# the threads too.  Studies draw figures through matplotlib's object API (no pyplot state), so
# threads are safe as well.
cores: 2
force-use-threads: true
# After an interruption (Ctrl-C, SIGTERM), the same command completes the run: outputs that
# Snakemake marked incomplete are rebuilt instead of stopping with IncompleteFilesException.
rerun-incomplete: true
