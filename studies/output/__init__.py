"""The output layer: every file the pipeline writes goes through this subpackage.

``model/`` is equations and numerics only; it never opens a file.  The studies compute tables,
figures and simulations and hand them here to be written:

- :mod:`studies.output.files`    the one public atomic writer (:func:`atomic_files`,
  :func:`atomic_write`) and the typed writers built on it: :func:`write_text` (report, manifest,
  check), :func:`write_csv` (tables), :func:`save_figure` (PNG);
- :mod:`studies.output.figures`  figure style (:func:`new_figure`, object API, thread-safe);
- :mod:`studies.output.logs`     the MCAP + Rerun logs of a simulation (:func:`write_logs`), fields
  derived from the simulation's named signals through a catalogue of known signals;
- :mod:`studies.output.markdown` Markdown helpers for ``report.md`` (tables, pole lists);
- :mod:`studies.output.joblog`   per-job log files: a Snakemake job's warnings and progress go to
  its ``log:`` file, not the console.

Why a subpackage of ``studies`` rather than a top-level package: it serves the studies only, it is
installed and copied with them (``pyproject.toml`` packages, the scratch workflow of
``tests/test_interrupt.py``) and nothing in ``model/`` may import it.  Importing it changes no
process-wide state: permissions are computed at write time from the umask read in
``/proc/self/status`` (never ``os.umask``), and the job-log hooks are installed by the first job
that asks for them, not at import.

The heavy writers (matplotlib, mcap, rerun) are imported lazily by the functions that need them.
"""

from .files import atomic_files, atomic_write, save_figure, write_csv, write_text
from .figures import new_figure

__all__ = ["atomic_files", "atomic_write", "write_text", "write_csv", "save_figure", "new_figure", "write_logs"]


def write_logs(*args, **kwargs):
    """:func:`studies.output.logs.write_logs` (imported on first use: mcap and rerun are heavy)."""
    from .logs import write_logs as _write_logs

    return _write_logs(*args, **kwargs)
