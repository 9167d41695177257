"""Imported once by the study workers' forkserver (:mod:`studies.output.worker`), before it forks
any worker: the heavy libraries the studies use and every study module (through the registry's
discovery), so that a worker starts with them loaded.  Nothing here opens a file that a worker
would go on using (no fonts, no figures: forked processes would share the file offsets).

Two of these start threads, which a fork does not carry over: pyarrow (through pandas) a jemalloc
background thread, which jemalloc's own fork handlers account for, and Rerun its Rust runtime.
Rerun supports forked children (it registers ``cleanup_if_forked_child`` with
``os.register_at_fork``) and a worker creates its recording, and so the recording's threads, after
the fork; preloading it saves each logging study ~0.35 s (checked: 50 worker runs of two
concurrent logging studies, ``.rrd`` content identical to an in-thread run's).

A failure here must not take the forkserver down: whatever does not import is imported again by
the worker that needs it, and fails there, in that job's log.  If the process that started the
forkserver is gone already (a query such as ``snakemake --summary`` ends before the imports do),
the rest is skipped and the forkserver exits.
"""

import gc
import importlib
import os

_PARENT = os.getppid()
MODULES = ("numpy", "scipy.linalg", "scipy.signal", "pandas", "yaml", "matplotlib.figure",
           "matplotlib.backends.backend_agg", "control", "mcap.writer", "zstandard", "model",
           "studies.registry", "studies.output.logs", "rerun")

# A worker re-runs the parent's main script unless the main module already has its path
# (multiprocessing.spawn: "if __file__ already has the setting we expect, there's nothing more to
# do").  The workers need nothing from it: their jobs are functions of studies.*, so mark it here,
# once, instead of running ``snakemake`` (and importing snakemake.cli) in every worker.
_main_script = os.environ.get("EV_STUDY_WORKERS_MAIN")
if _main_script:
    import sys

    sys.modules["__main__"].__file__ = _main_script

gc.disable()      # no collection passes over the growing heap while importing (frozen below)
try:
    for _name in MODULES:
        if os.getppid() != _PARENT:
            os._exit(0)
        importlib.import_module(_name)
    from studies import registry

    registry.studies()
except Exception:  # noqa: BLE001 - see the module docstring
    pass

# everything loaded so far lives as long as the workers: keep the garbage collector of each worker
# off it (the gc.freeze recipe for fork without exec: no collection pass touches, and so copies,
# those pages, and a worker's collections stay short)
gc.freeze()
gc.enable()

# tell the parent that the imports are done (studies.output.worker: until then it runs one job itself)
_ready = os.environ.get("EV_STUDY_WORKERS_READY")
if _ready and os.getppid() == _PARENT:          # (a parent gone already would not remove it)
    try:
        with open(_ready, "w") as _f:
            _f.write("ready\n")
    except OSError:
        pass
