"""Atomic file output: the one writer behind every file of the pipeline.

:func:`atomic_files` writes one or several files to temporaries in their target directories
(``.<name>.<random>.tmp``, same file system) and renames them over their final names only when the
caller's block finished without error (each temporary flushed to disk first); on any error the
temporaries are removed and existing files under the final names are left as they were.  So no
final name ever holds a half-written file; an interrupted run leaves at most stale temporaries,
which are not outputs.  The files get the usual permissions ``0o666 & ~umask``; the umask is read
from ``/proc/self/status`` at write time, without calling ``os.umask`` (which changes the process
state and would race with Snakemake's job threads).

:func:`atomic_write` is the one-file case; :func:`write_text`, :func:`write_csv` and
:func:`save_figure` are the typed writers the studies, the report, the manifest and the check use;
the MCAP + Rerun writer (:mod:`studies.output.logs`) uses :func:`atomic_files` for its pair.
Each written file is reported at INFO level on the ``studies.output`` logger (a Snakemake job's
``log:`` file, see :mod:`studies.output.joblog`).
"""

from __future__ import annotations

import contextlib
import logging
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

__all__ = ["atomic_files", "atomic_write", "write_text", "write_csv", "csv_float", "save_figure", "file_mode"]

log = logging.getLogger("studies.output")
_DEFAULT_UMASK = 0o022


def _umask() -> int:
    """The process umask, read without changing it (``/proc/self/status``; 022 where unavailable)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    return _DEFAULT_UMASK


def file_mode() -> int:
    """Permissions of a new output file: ``0o666 & ~umask``, the mode ``open()`` would give it."""
    return 0o666 & ~_umask()


def _temp_beside(final: Path, mode: int) -> Path:
    """An empty temporary file next to ``final`` (same file system, so ``os.replace`` is atomic)."""
    final.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{final.name}.", suffix=".tmp", dir=final.parent)
    try:
        os.fchmod(fd, mode)  # mkstemp makes 0600; outputs get the usual permissions
    finally:
        os.close(fd)
    return Path(tmp)


def _fsync(path: Path) -> None:
    with open(path, "rb+") as f:
        os.fsync(f.fileno())


@contextlib.contextmanager
def atomic_files(*paths: str | os.PathLike, fsync: bool = True) -> Iterator[list[Path]]:
    """Yield one temporary path per final path; on success rename them all into place.

    ::

        with atomic_files(mcap_path, rrd_path) as (tmp_mcap, tmp_rrd):
            write(tmp_mcap); write(tmp_rrd)      # final names untouched until here

    The renames happen one after another once every file is complete (a crash between two
    renames can leave a new file beside an old one, never a partial one).
    """
    finals = [Path(p) for p in paths]
    if len({f.resolve() for f in finals}) != len(finals):
        raise ValueError(f"the same file given twice: {[str(f) for f in finals]}")
    mode = file_mode()
    temps: list[Path] = []
    try:
        for final in finals:
            temps.append(_temp_beside(final, mode))
        yield list(temps)
        for tmp in temps:
            if fsync:
                _fsync(tmp)
        for tmp, final in zip(temps, finals):
            os.replace(tmp, final)
    except BaseException:
        for tmp in temps:
            tmp.unlink(missing_ok=True)
        raise
    for final in finals:
        log.info("wrote %s (%d bytes)", final, final.stat().st_size)


def atomic_write(path: str | os.PathLike, write: Callable[[Path], object], *, fsync: bool = True) -> None:
    """Write one file through ``write(tmp_path)`` then rename: never a half-written ``path``."""
    with atomic_files(path, fsync=fsync) as (tmp,):
        write(tmp)


def write_text(path: str | os.PathLike, text: str) -> None:
    """A UTF-8 text file (report, manifest, check), atomically."""
    atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


#: significant digits of every float in a table (see :func:`write_csv`)
CSV_DIGITS = 15


def csv_float(x: float) -> float:
    """The value a table holds for ``x``: ``x`` rounded to :data:`CSV_DIGITS` significant digits."""
    return float(f"{x:.{CSV_DIGITS}g}")


def _csv_text(x: float) -> str:
    """``repr`` of :func:`csv_float`: shortest text that reads back as the rounded value; blank for NaN."""
    return "" if x != x else repr(csv_float(x))


def write_csv(df, path: str | os.PathLike) -> None:
    """Tidy CSV, floats to 15 significant digits, blank for undefined values; never inf.

    Every float is written as ``repr(float(f"{x:.15g}"))``: rounded to 15 significant digits,
    then the shortest text that reads back as that rounded double.  So arithmetic noise in the
    16th-17th digit (``0.4929999999999999``) is written ``0.493``, while whole numbers keep their
    float look (``4.0``, so a column reads back as float) and ``1e-05`` style stays as ``repr``
    writes it.  Why this is safe:

    * round trip: reading a table back gives the double nearest the 15-digit decimal, which is
      within half a unit of the 15th significant digit of the computed value: at most
      ``5e-15`` relative (worst case for a mantissa ``1.00...``; typically ~1e-16), far below the
      golden comparison's ``1e-6`` (tests/test_golden.py), so the goldens hold;
    * byte-reproducibility: the text is a pure function of the double, so identical results give
      identical bytes; and any 15-digit decimal reads back to a double whose ``%.15g`` is that
      decimal again (15 <= DBL_DIG), so rewriting a table that was read back changes no byte.
    """
    import numpy as np

    if df.select_dtypes("number").apply(lambda c: np.isinf(c).any()).any():
        raise ValueError(f"{path}: refusing to write inf into a table")
    out = df.copy()
    for col in out.columns:
        if out[col].dtype.kind == "f":
            out[col] = [_csv_text(float(v)) for v in out[col]]
    atomic_write(path, lambda tmp: out.to_csv(tmp, index=False, lineterminator="\n"))


def save_figure(fig, path: str | os.PathLike) -> None:
    """PNG with fixed metadata (no timestamps, so reruns give the same bytes)."""
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=110, metadata={"Software": None}))


def write_or_check(files, root, check: bool, compare) -> int:
    """The tools' last step (``tools/import_fastsim.py``, ``tools/generate_pybamm_cell.py``): ``files``
    (``{path relative to root: text}``) written under ``root`` through :func:`write_text`, or with
    ``check`` compared instead by ``compare(files, root) -> [problem, ...]``, each problem printed; the
    exit status (1 if any file differs)."""
    root = Path(root)
    if check:
        problems = compare(files, root)
        for problem in problems:
            print(problem)
        print(f"{len(files)} files checked: " + ("all agree" if not problems else f"{len(problems)} differ"))
        return 1 if problems else 0
    for rel, text in files.items():
        write_text(root / rel, text)
        print(f"wrote {rel}")
    return 0
