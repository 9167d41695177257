"""Shared fixtures: the paper's parameter set (paper Section 5.3) as loaded by the project."""

from __future__ import annotations

import os
import pathlib
import tempfile

# Nothing of a test run goes to the user's home directory: matplotlib (imported by python-control)
# keeps its config and font cache in a temporary folder unless MPLCONFIGDIR is set already.
os.environ.setdefault("MPLCONFIGDIR", tempfile.mkdtemp(prefix="ev-powertrain-mpl-"))

import pytest
import yaml

import model
from studies.settings import load_parameters

import numpy as np

REPO = pathlib.Path(__file__).resolve().parents[1]
PAPER_YAML = REPO / "config" / "paper.yaml"


def fig3_matrices(p: model.Parameters, formulation: str = "paper") -> tuple[np.ndarray, np.ndarray]:
    """THE test oracle: the unified model's A and B written by hand, term by term, not from model code.

    ``"paper"`` is the paper's Figure 3 (Section 5.3); ``"thevenin"`` the series Thevenin circuit
    (docs/model.md): ``Cth dVc/dt = ia - Vc/Rth``, ``La dia/dt = Voc - Vc - (Ra + Rs) ia - Kv wm``.
    The model builds these matrices by composing its subsystems; every test that needs the
    hand-written matrices takes them from here.
    """
    b, d = p.battery, p.drivetrain
    Rth, Cth, Rs, Qnom = b.Rth, b.Cth, b.Rs, b.Qnom
    Ra, La, Kt, Kv, Jeq, Beq = d.Ra, d.La, d.Kt, d.Kv, d.Jeq, d.Beq
    if formulation == "paper":
        A = np.array([
            [-1 / (Rth * Cth), -1 / Cth, 0, 0],
            [1 / La, -(Ra + Rs) / La, -Kv / La, 0],
            [0, Kt / Jeq, -Beq / Jeq, 0],
            [0, -1 / Qnom, 0, 0],
        ])
        B = np.array([[1 / (Rth * Cth), 0], [0, 0], [0, -1 / Jeq], [0, 0]])
    elif formulation == "thevenin":
        A = np.array([
            [-1 / (Rth * Cth), 1 / Cth, 0, 0],
            [-1 / La, -(Ra + Rs) / La, -Kv / La, 0],
            [0, Kt / Jeq, -Beq / Jeq, 0],
            [0, -1 / Qnom, 0, 0],
        ])
        B = np.array([[0, 0], [1 / La, 0], [0, -1 / Jeq], [0, 0]])
    else:
        raise AssertionError(formulation)
    return A, B


#: "equal to rounding": a few units in the last place, and exact zeros stay exact (structure)
ROUNDING_RTOL = 4 * float(np.finfo(float).eps)


def assert_equal_to_rounding(actual, desired, err_msg: str = "") -> None:
    np.testing.assert_allclose(np.asarray(actual, float), np.asarray(desired, float), rtol=ROUNDING_RTOL, atol=0,
                               err_msg=err_msg)


@pytest.fixture(scope="session")
def oracle():
    """:func:`fig3_matrices` as a fixture: ``oracle(p, formulation) -> (A, B)``."""
    return fig3_matrices


@pytest.fixture(scope="session")
def paper_params() -> model.Parameters:
    """``load_parameters(config/paper.yaml)`` (immutable, so shared by the session)."""
    return load_parameters(PAPER_YAML)


@pytest.fixture
def paper_config() -> dict:
    """The raw YAML mapping of config/paper.yaml, a fresh copy per test (tests may mutate it)."""
    with open(PAPER_YAML) as f:
        return yaml.safe_load(f)


# ============================================================================ the pipeline marker
#: the test being set up or run (set by pytest_runtest_setup), for the marker guard in snakemake_env
_CURRENT: list = []


#: full pipeline runs that selected tests need, started in the background when collection ends
#: (see pytest_collection_finish): fixture name -> {"results", "log", "rc"}
_BACKGROUND: dict = {}
_BACKGROUND_THREAD: list = []
_BACKGROUND_PROCS: list = []
#: fixture -> what it is; each is one clean full run with the paper's config into its own directory
BACKGROUND_RUNS = {"pipeline_results": "pipeline", "second_pipeline_results": "second"}


def pytest_collection_modifyitems(config, items):
    """Every test that uses a full pipeline run (``pipeline_results``, ``second_pipeline_results``,
    directly or through another fixture, e.g. a copy of it) is a ``pipeline`` test:
    ``-m "not pipeline"`` then never starts Snakemake.

    The pipeline tests run after all the others (stable order otherwise): the full runs, started
    in the background as collection ends, one after the other, then overlap the fast tests (a
    run uses about one core, pytest the other) instead of preceding them.
    """
    for item in items:
        if set(BACKGROUND_RUNS) & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.pipeline)
    items.sort(key=lambda item: item.get_closest_marker("pipeline") is not None)


def pytest_collection_finish(session):
    """Start the full runs the selected tests need, in one background thread, one after the other
    (two runs never compete with each other; the second run stays a clean, independent run)."""
    import subprocess
    import sys
    import threading

    wanted = [name for name in BACKGROUND_RUNS
              if any(name in getattr(item, "fixturenames", ()) for item in session.items)]
    if not wanted or session.config.option.collectonly:
        return
    for name in wanted:
        results = session.config._tmp_path_factory.mktemp(BACKGROUND_RUNS[name]) / "results"
        _BACKGROUND[name] = {"results": results, "log": results.parent / "snakemake.log", "rc": None}
    envs = {name: snakemake_env(_BACKGROUND[name]["results"].parent) for name in wanted}

    def run_all():
        for name in wanted:
            run = _BACKGROUND[name]
            cmd = [sys.executable, "-m", "snakemake", "--cores", "2", "--config", f"results={run['results']}"]
            with open(run["log"], "w") as out:
                proc = subprocess.Popen(cmd, cwd=REPO, env=envs[name], stdout=out, stderr=subprocess.STDOUT)
                _BACKGROUND_PROCS.append(proc)
                run["rc"] = proc.wait()

    thread = threading.Thread(target=run_all, name="background pipeline runs", daemon=True)
    thread.start()
    _BACKGROUND_THREAD.append(thread)


def _wait_background() -> None:
    for thread in _BACKGROUND_THREAD:
        thread.join(timeout=1800)


def _background_run(name: str) -> pathlib.Path:
    """Wait for the background runs; ``name``'s results, or an error with the end of its output."""
    _wait_background()
    run = _BACKGROUND[name]
    if run["rc"] != 0:
        raise AssertionError(f"snakemake failed ({run['rc']}):\n{run['log'].read_text()[-6000:]}")
    return run["results"]


def pytest_sessionfinish(session):
    for proc in _BACKGROUND_PROCS:      # an aborted session: do not leave a run going
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def pytest_runtest_setup(item):
    _CURRENT[:] = [item]
    if _BACKGROUND_THREAD and item.get_closest_marker("pipeline") is not None:
        _wait_background()      # no other Snakemake run in the repository while those run


def pytest_runtest_teardown(item):
    _CURRENT.clear()


def snakemake_env(tmp: pathlib.Path) -> dict:
    """Environment for a Snakemake subprocess: rerun's config and caches kept out of ``~``.

    Every Snakemake subprocess of the tests gets its environment here, so this is where the
    ``pipeline`` marker is enforced: a test (or its fixture) that starts Snakemake without the
    marker fails, naming itself, instead of silently slowing the fast lane.
    """
    import os

    if _CURRENT and _CURRENT[0].get_closest_marker("pipeline") is None:
        raise AssertionError(f"{_CURRENT[0].nodeid} runs Snakemake but is not marked pytest.mark.pipeline")
    env = dict(os.environ)
    for var in ("XDG_CONFIG_HOME", "XDG_CACHE_HOME", "XDG_DATA_HOME"):
        env[var] = str(tmp / var.lower())
    env["MPLBACKEND"] = "Agg"
    # the optional FASTSim rule (studies/fastsim_live.py) stays out of the pipeline tests' runs, so
    # their outputs are the declared ones with or without the extra; its own test turns it on
    env.setdefault("EV_FASTSIM_LIVE", "0")
    return env


def run_snakemake(results: pathlib.Path, *args: str, check: bool = True, timeout: float = 600):
    """``snakemake --cores 2 ARGS --config results=RESULTS`` in the repository; returns the CompletedProcess."""
    import subprocess
    import sys

    # --config takes several values: it goes last so that targets in ARGS stay targets
    cmd = [sys.executable, "-m", "snakemake", "--cores", "2", *args, "--config", f"results={results}"]
    proc = subprocess.run(cmd, cwd=REPO, env=snakemake_env(results.parent), capture_output=True, text=True,
                          timeout=timeout)
    if check and proc.returncode != 0:
        raise AssertionError(f"snakemake failed ({proc.returncode}):\n{proc.stdout[-3000:]}\n{proc.stderr[-5000:]}")
    return proc


@pytest.fixture(scope="session")
def pipeline_results(tmp_path_factory) -> pathlib.Path:
    """One full pipeline run with the paper's config into a temporary results directory (shared).

    Started in the background when collection ends (:func:`pytest_collection_finish`); this waits
    for it.  Without that (e.g. a plugin reordering), it runs here."""
    if "pipeline_results" in _BACKGROUND:
        return _background_run("pipeline_results")
    results = tmp_path_factory.mktemp("pipeline") / "results"
    proc = run_snakemake(results)
    (results.parent / "snakemake.log").write_text(proc.stdout + proc.stderr)   # its console, as in the background
    return results


@pytest.fixture(scope="session")
def second_pipeline_results(tmp_path_factory) -> pathlib.Path:
    """A second full run from clean into another results directory (the reproducibility tests),
    after the first one, in the background like it."""
    if "second_pipeline_results" in _BACKGROUND:
        return _background_run("second_pipeline_results")
    results = tmp_path_factory.mktemp("second") / "results"
    run_snakemake(results)
    return results


def run_entry_point(*args: str, cwd: pathlib.Path = REPO):
    """Run a command-line entry point *in this process*, as ``python ARGS`` would (``-m module ...``
    or ``script.py ...``): ``runpy`` with ``sys.argv`` set, stdout and stderr captured, ``SystemExit``
    turned into the return code (an uncaught exception gives 1 and its traceback on stderr).

    Interpreter start-up and the numerical imports (~2 s a process) are what a subprocess adds; the
    entry point's own code is the same, so the tests of every command run in milliseconds.  A few
    tests still run real subprocesses to prove the wiring (``tests/test_cli.py``).
    """
    import contextlib
    import io
    import runpy
    import subprocess
    import sys
    import traceback

    import warnings

    out, err = io.StringIO(), io.StringIO()
    argv0, code = sys.argv, 0
    old_cwd = os.getcwd()
    try:
        os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), warnings.catch_warnings():
            # runpy warns that the module is imported already (it is: this process imported studies)
            warnings.filterwarnings("ignore", category=RuntimeWarning, message=".*found in sys.modules.*")
            try:
                if args[0] == "-m":
                    sys.argv = [args[1], *args[2:]]
                    runpy.run_module(args[1], run_name="__main__", alter_sys=True)
                else:
                    sys.argv = list(args)
                    # the interpreter puts a script's folder first on sys.path (its sibling modules)
                    sys.path.insert(0, os.path.dirname(os.path.abspath(args[0])))
                    try:
                        runpy.run_path(args[0], run_name="__main__")
                    finally:
                        sys.path.pop(0)
            except SystemExit as e:
                code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
                if not isinstance(e.code, (int, type(None))):
                    print(e.code, file=sys.stderr)
            except Exception:                                    # noqa: BLE001 - reported like the interpreter
                traceback.print_exc()
                code = 1
    finally:
        sys.argv = argv0
        os.chdir(old_cwd)
    return subprocess.CompletedProcess(["python", *args], code, out.getvalue(), err.getvalue())
