"""Per-job log files: a Snakemake job's warnings and progress go to its ``log:`` file.

The workflow profile runs jobs as threads of one process, so redirecting ``sys.stdout`` or
``sys.stderr`` would mix jobs.  Instead :func:`job_log` binds a log file to the *current thread*:
records of the ``studies`` loggers and Python warnings raised in that thread are written there.
Outside a job (tests, ``python -m studies.check``) nothing changes: warnings are shown as usual
and ``studies`` records at WARNING and above reach ``logging.lastResort`` (stderr).

The two hooks (a handler on the ``studies`` logger, a wrapper of ``warnings.showwarning``) are
installed by the first :func:`job_log`, never at import.
"""

from __future__ import annotations

import contextlib
import logging
import os
import threading
import time
import warnings
from collections.abc import Iterator
from pathlib import Path

__all__ = ["job_log"]

_local = threading.local()
_install_lock = threading.Lock()
_installed = False


class _ThreadHandler(logging.Handler):
    def emit(self, record: logging.LogRecord) -> None:
        stream = getattr(_local, "stream", None)
        if stream is not None:
            try:
                stream.write(self.format(record) + "\n")
                stream.flush()
            except Exception:  # pragma: no cover - never let logging break a job
                self.handleError(record)
        elif record.levelno >= logging.WARNING and logging.lastResort is not None:
            logging.lastResort.handle(record)


def _install() -> None:
    global _installed
    with _install_lock:
        if not _installed:
            logger = logging.getLogger("studies")
            handler = _ThreadHandler()
            handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
            logger.addHandler(handler)
            logger.setLevel(logging.INFO)
            logger.propagate = False
            _installed = True
        # (re)wrap warnings.showwarning if someone (warnings.catch_warnings) restored another one
        current = warnings.showwarning
        if getattr(current, "_job_log", False):
            return

        def showwarning(message, category, filename, lineno, file=None, line=None):
            stream = getattr(_local, "stream", None)
            if stream is None or file is not None:
                return current(message, category, filename, lineno, file, line)
            stream.write(warnings.formatwarning(message, category, filename, lineno, line))
            stream.flush()

        showwarning._job_log = True
        warnings.showwarning = showwarning


@contextlib.contextmanager
def job_log(path: str | os.PathLike, name: str) -> Iterator[logging.Logger]:
    """Send this thread's ``studies`` log records and warnings to ``path`` (truncated) while the
    block runs; yields the job's logger (``studies.<name>``).  The file records start, end and
    wall time; it is not an output of the study (not in the manifest, not reproducible)."""
    _install()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    logger = logging.getLogger(f"studies.{name}")
    previous = getattr(_local, "stream", None)
    start = time.perf_counter()
    with open(path, "w", encoding="utf-8") as stream:
        _local.stream = stream
        try:
            logger.info("start")
            yield logger
            logger.info("done in %.2f s", time.perf_counter() - start)
        except BaseException as err:
            logger.error("failed after %.2f s: %s: %s", time.perf_counter() - start, type(err).__name__, err)
            raise
        finally:
            _local.stream = previous
