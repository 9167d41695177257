"""The output layer (studies/output/): the one atomic writer and the per-job log files.

The MCAP/Rerun writer built on it is tested in test_logs.py; the pipeline's use of both in
test_pipeline.py, test_reproducibility.py and test_interrupt.py.
"""

from __future__ import annotations

import os
import threading
import warnings
from pathlib import Path

import pandas as pd
import pytest

from conftest import REPO
from studies.output import atomic_files, atomic_write, write_csv, write_text
from studies.output.files import file_mode
from studies.output.joblog import job_log


def _temps(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir() if p.name.endswith(".tmp"))


def test_atomic_write_renames_a_complete_file_with_normal_permissions(tmp_path):
    path = tmp_path / "sub" / "a.txt"
    write_text(path, "hello\n")
    assert path.read_text() == "hello\n"
    assert path.stat().st_mode & 0o777 == file_mode() == 0o666 & ~_umask()
    assert _temps(path.parent) == []


def test_a_failing_write_leaves_the_old_files_and_no_temporary(tmp_path):
    a, b = tmp_path / "a.bin", tmp_path / "b.bin"
    a.write_bytes(b"old a")
    b.write_bytes(b"old b")
    with pytest.raises(OSError, match="simulated"):
        with atomic_files(a, b) as (ta, tb):
            ta.write_bytes(b"new a")
            tb.write_bytes(b"half")
            raise OSError("disk full (simulated)")
    assert a.read_bytes() == b"old a" and b.read_bytes() == b"old b"
    assert _temps(tmp_path) == []
    with atomic_files(a, b) as (ta, tb):
        ta.write_bytes(b"new a")
        tb.write_bytes(b"new b")
        assert a.read_bytes() == b"old a"            # nothing under the final names before the end
    assert a.read_bytes() == b"new a" and b.read_bytes() == b"new b"


def test_the_same_file_twice_is_refused(tmp_path):
    with pytest.raises(ValueError, match="twice"):
        with atomic_files(tmp_path / "x", tmp_path / "x"):
            pass


def test_write_csv_refuses_inf(tmp_path):
    with pytest.raises(ValueError, match="inf"):
        write_csv(pd.DataFrame({"a": [1.0, float("inf")]}), tmp_path / "t.csv")
    assert list(tmp_path.iterdir()) == []


def test_write_csv_writes_floats_to_15_significant_digits(tmp_path):
    """Noise beyond the 15th digit goes, whole numbers stay floats, NaN is blank, text and ints stay."""
    df = pd.DataFrame({"name": ["a", "b", "c", "d"], "n": [1, 2, 3, 4],
                       "x": [0.1 + 0.2, 4.0, float("nan"), -1.2345678901234567e-05]})
    assert repr(float(df["x"][0])) == "0.30000000000000004"        # noise in the 17th digit
    write_csv(df, tmp_path / "t.csv")
    lines = (tmp_path / "t.csv").read_text().splitlines()
    assert lines[0] == "name,n,x"
    assert lines[1:] == ["a,1,0.3", "b,2,4.0", "c,3,", "d,4,-1.23456789012346e-05"]


def test_write_csv_round_trip_loses_at_most_half_a_unit_of_the_15th_digit(tmp_path):
    """Read back, every float is within 5e-15 relative of the computed one; rewriting it changes
    no byte (so a table read back and written again is byte-identical)."""
    import numpy as np

    rng = np.random.default_rng(0)
    x = np.concatenate([rng.standard_normal(2000) * 10.0 ** rng.integers(-12, 12, 2000),
                        1 + rng.random(500) * 1e-3, [0.0, -0.0, 1.0, 1e300, 5e-324]])
    write_csv(pd.DataFrame({"x": x}), tmp_path / "a.csv")
    back = pd.read_csv(tmp_path / "a.csv")["x"].to_numpy()
    rel = np.abs(back - x) / np.where(x == 0, 1.0, np.abs(x))
    assert rel[:-1].max() <= 5e-15           # the subnormal 5e-324 has no 15 digits to keep
    assert rel.max() > 0                     # it does round (not full repr precision)
    write_csv(pd.DataFrame({"x": back}), tmp_path / "b.csv")
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


def test_one_public_writer():
    """No module outside studies/output/files.py makes temporary files or renames outputs."""
    writer = REPO / "studies" / "output" / "files.py"
    offenders = [str(p.relative_to(REPO)) for d in ("model", "studies") for p in (REPO / d).rglob("*.py")
                 if p != writer and any(s in p.read_text() for s in ("mkstemp", "os.replace(", "_atomic("))]
    assert offenders == []
    model_io = [str(p.relative_to(REPO)) for p in (REPO / "model").rglob("*.py")
                if any(s in p.read_text() for s in ("write_text(", "to_csv(", "savefig(", "open(path, \"w"))]
    assert model_io == []
    assert not (REPO / "model" / "logs.py").exists()
    assert "logs" not in (REPO / "model" / "__init__.py").read_text()


def test_job_log_captures_this_threads_warnings_and_progress_only(tmp_path):
    import logging

    seen_outside = []

    def job(name):
        with job_log(tmp_path / f"{name}.log", name) as log:
            log.info("progress of %s", name)
            warnings.warn(f"warning from {name}", UserWarning, stacklevel=1)
            write_text(tmp_path / f"{name}.txt", name)

    threads = [threading.Thread(target=job, args=(n,)) for n in ("alpha", "beta")]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for name, other in (("alpha", "beta"), ("beta", "alpha")):
        text = (tmp_path / f"{name}.log").read_text()
        assert f"progress of {name}" in text and f"warning from {name}" in text
        assert f"wrote {tmp_path / name}.txt" in text and " done in " in text
        assert other not in text.replace(str(tmp_path), "")
    # outside a job nothing is captured: warnings are shown as usual
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        warnings.warn("outside", UserWarning)
        seen_outside = [str(w.message) for w in caught]
    assert seen_outside == ["outside"]
    logging.getLogger("studies.test").info("not in any job log")
    assert all("not in any job log" not in p.read_text() for p in tmp_path.glob("*.log"))


def _umask() -> int:
    m = os.umask(0o022)
    os.umask(m)
    return m
