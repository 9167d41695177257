"""Study jobs in worker processes (studies/output/worker.py): the job's log, its failure, and no
worker outliving the process that started it.  No Snakemake here (the pipeline tests run the
workers for real, tests/test_interrupt.py interrupts them); a plain Python parent stands in for it."""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path

import pytest

from studies.output import worker

pytestmark = pytest.mark.skipif(not worker.enabled(), reason="no forkserver start method here")

REPO = Path(__file__).resolve().parents[1]


# ------------------------------------------------------------------------ jobs (module level: they pickle)
def _job_ok(path: str) -> None:
    Path(path).write_text(str(os.getpid()))
    logging.getLogger("studies.tjob").info("progress line")
    warnings.warn("a warning from the job", UserWarning)


def _job_fails(message: str) -> None:
    raise ValueError(message)


def _job_exits() -> None:
    os._exit(3)


@pytest.fixture
def workers():
    """The forkserver started and done importing (before that, one job runs in the calling thread)."""
    assert worker.start()
    deadline = time.monotonic() + 120
    while not worker._forkserver_ready() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert worker._forkserver_ready()


# ------------------------------------------------------------------------ tests
def test_a_job_runs_in_a_worker_and_logs_to_its_file(workers, tmp_path):
    out, log = tmp_path / "pid.txt", tmp_path / "logs" / "tjob.log"
    worker.run("tjob", log, _job_ok, str(out))
    assert int(out.read_text()) != os.getpid()            # another process did it
    text = log.read_text()
    assert " INFO studies.tjob: start" in text and "progress line" in text and " done in " in text
    assert "UserWarning: a warning from the job" in text   # warnings go to the job's log, as in a thread


def test_a_failing_study_fails_naming_it_and_its_log_with_the_traceback_in_the_log(workers, tmp_path):
    log = tmp_path / "bad.log"
    with pytest.raises(worker.JobFailed) as info:
        worker.run("bad", log, _job_fails, "the reason", label="study bad")
    message = str(info.value)
    assert message.startswith("study bad failed in its worker process: ValueError: the reason")
    assert str(log) in message and "Traceback" in message
    text = log.read_text()
    assert "Traceback (most recent call last)" in text and "ValueError: the reason" in text
    assert "ERROR studies.bad: failed after" in text


def test_a_worker_that_dies_without_a_result_fails_the_job(workers, tmp_path):
    with pytest.raises(worker.JobFailed, match=r"job gone: its worker process ended \(exit code 3\)"):
        worker.run("gone", tmp_path / "gone.log", _job_exits)


def test_without_workers_the_job_runs_in_the_calling_thread(tmp_path, monkeypatch):
    monkeypatch.setattr(worker, "_context", False)        # as EV_STUDY_WORKERS=0 decides it
    out, log = tmp_path / "pid.txt", tmp_path / "tjob.log"
    worker.run("tjob", log, _job_ok, str(out))
    assert int(out.read_text()) == os.getpid()
    assert "progress line" in log.read_text()


@pytest.mark.parametrize("value,expected", [("0", False), ("off", False), ("no", False), ("1", True), ("", True)])
def test_the_environment_variable_turns_workers_off(monkeypatch, value, expected):
    monkeypatch.setenv(worker.ENV, value)
    assert worker.enabled() is expected


PARENT = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    sys.path[:0] = [{repo!r}, {tests!r}]
    from studies.output import worker
    import test_worker

    if __name__ == "__main__":
        worker.start()
        while not worker._forkserver_ready():      # else the first job runs here, in this thread
            time.sleep(0.05)
        worker.run("slow", {log!r}, test_worker._job_slow, {started!r}, {finished!r})
""")


#: the slow job's length: far longer than a worker takes to notice its parent is gone, so a worker that outlives
#: its parent is caught by the file it writes at the end, not by a stopwatch
SLOW_JOB_S = 30.0


def _job_slow(started: str, finished: str) -> None:
    Path(started).write_text(str(os.getpid()))
    time.sleep(SLOW_JOB_S)
    Path(finished).write_text("a worker wrote after its parent was killed")


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.pipeline          # slow lane: real interpreters and a forkserver, ~3 s
@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads /proc")
def test_a_worker_exits_when_its_parent_is_killed(tmp_path):
    """kill -9 of the parent (Snakemake's stand-in): its worker exits long before its job would end (a
    timeout, not a measured duration: a busy machine may take longer to schedule it) and writes nothing more."""
    started, finished = tmp_path / "started", tmp_path / "finished"
    script = tmp_path / "parent.py"
    script.write_text(PARENT.format(repo=str(REPO), tests=str(Path(__file__).parent), log=str(tmp_path / "slow.log"),
                                    started=str(started), finished=str(finished)))
    parent = subprocess.Popen([sys.executable, str(script)], cwd=REPO, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while not started.exists() and parent.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        assert started.exists(), "the worker did not start"
        time.sleep(0.05)
        child = int(started.read_text())
        assert child != parent.pid and _alive(child)
        parent.send_signal(signal.SIGKILL)
        parent.wait()
        deadline = time.monotonic() + SLOW_JOB_S / 2
        while _alive(child) and time.monotonic() < deadline:
            time.sleep(0.01)
        assert not _alive(child), "the worker outlived its parent"
        assert not finished.exists()
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()
        if "child" in locals() and _alive(child):
            os.kill(child, signal.SIGKILL)


RERUN_PARENT = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    sys.path[:0] = [{repo!r}, {tests!r}]
    import os
    if __name__ != "__main__":          # a worker running this script again, as __mp_main__
        Path({marker!r}).write_text(__name__)
    from studies.output import worker
    import test_worker

    if __name__ == "__main__":
        worker.start()
        while not worker._forkserver_ready():
            time.sleep(0.05)
        worker.run("ok", {log!r}, test_worker._job_ok, {out!r})
        print(os.getpid())
""")


@pytest.mark.pipeline          # slow lane: real interpreters and a forkserver, ~3 s
def test_workers_do_not_run_the_parents_main_script_again(tmp_path):
    """A worker of a parent started as a script (the ``snakemake`` console script) would run that
    script again as ``__mp_main__`` (for snakemake: importing snakemake.cli, ~0.8 s a worker); the
    forkserver marks it as loaded instead (studies/output/_preload.py)."""
    marker, out = tmp_path / "rerun", tmp_path / "pid.txt"
    script = tmp_path / "parent.py"
    script.write_text(RERUN_PARENT.format(repo=str(REPO), tests=str(Path(__file__).parent), marker=str(marker),
                                          log=str(tmp_path / "ok.log"), out=str(out)))
    proc = subprocess.run([sys.executable, str(script)], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert out.exists() and int(out.read_text()) != int(proc.stdout.split()[-1])   # the job ran in a worker
    assert not marker.exists(), "a worker ran the parent's main script again"


def test_while_the_forkserver_imports_one_job_runs_in_the_calling_thread(workers, tmp_path, monkeypatch):
    """The first second or so of a run: the forkserver is still importing and Snakemake's process
    has everything loaded, so one job runs in the calling thread; once the forkserver has written
    its ready file, jobs go to workers."""
    assert worker.start()
    ready = tmp_path / "ready"                     # not there yet: the forkserver is importing
    monkeypatch.setattr(worker, "_ready_file", str(ready))
    out = tmp_path / "pid.txt"
    worker.run("early", tmp_path / "early.log", _job_ok, str(out))
    assert int(out.read_text()) == os.getpid()
    assert "progress line" in (tmp_path / "early.log").read_text()
    ready.write_text("ready\n")
    worker.run("later", tmp_path / "later.log", _job_ok, str(out))
    assert int(out.read_text()) != os.getpid()
    assert worker._ready_file is None and not ready.exists()     # seen once, then removed


def test_ready_files_of_killed_parents_are_removed(tmp_path, monkeypatch):
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f"{worker.READY_PREFIX}{dead.pid}-0123abcd.ready"
    mine = tmp_path / f"{worker.READY_PREFIX}{os.getpid()}-4567ef.ready"
    stale.write_text("ready\n")
    mine.write_text("ready\n")
    worker._remove_stale_ready_files()
    assert not stale.exists() and mine.exists()
