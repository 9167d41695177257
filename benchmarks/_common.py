"""What every benchmark shares: one BLAS thread (set before numpy loads), best-of-N timing, the machine line.

The benchmarks run BLAS single-threaded by default, as the pipeline's jobs do (each job has its
own core; ``Snakefile`` sets the same variables): on this 2-core machine a threaded BLAS made the
same matrix product anywhere from 2x faster to 2x slower, depending on what else ran, so the
ratios jumped between runs.  Set ``OPENBLAS_NUM_THREADS`` (or ``OMP_NUM_THREADS``) to measure
another setting; :func:`machine` prints the one in force.
"""

from __future__ import annotations

import os
import platform
import sys
import time
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def best(f, repeat: int = 3, clock=time.perf_counter):
    """``(smallest time [s] of repeat calls of f, the last result)``: wall time, or ``clock`` (e.g.
    ``time.process_time``: CPU time, robust against other jobs on a shared machine)."""
    times, out = [], None
    for _ in range(repeat):
        t0 = clock()
        out = f()
        times.append(clock() - t0)
    return min(times), out


def machine() -> str:
    """One line: CPU count, Python, numpy and the BLAS threads in force."""
    import numpy as np

    return (f"machine: {os.cpu_count()} cores, {platform.processor() or platform.machine()}, Python "
            f"{platform.python_version()}, numpy {np.__version__}, BLAS threads "
            f"{os.environ.get('OPENBLAS_NUM_THREADS')}")
