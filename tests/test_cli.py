"""Every command-line entry point (issue 10, "a first run that goes well"): ``--help`` exits 0 with a
usage line naming the command, and the commands do something useful.

* ``python -m studies.<study>`` for each declared study (and ``python -m studies run <study>``)
  runs that one study into a results directory through :func:`studies.cli.main`: exactly the
  declared outputs, the tables equal to the study's ``compute`` on the same config;
* a bad config file or value stops it with one ``Invalid configuration:`` line before anything
  is written;
* ``python -m studies.check`` takes ``--help`` as help, not as a results directory.
"""

from __future__ import annotations

import subprocess
import sys

import pandas as pd
import pytest
import yaml

from conftest import PAPER_YAML, REPO, run_entry_point
from studies import registry, settings


def _run(*args: str, cwd=REPO, timeout: float = 180) -> subprocess.CompletedProcess:
    """The entry point in this process (conftest.run_entry_point): its own code, without the ~2 s
    interpreter start and imports of a subprocess; :func:`_subprocess` runs a real one."""
    return run_entry_point(*args, cwd=cwd)


def _subprocess(*args: str, cwd=REPO, timeout: float = 180) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *args], cwd=cwd, capture_output=True, text=True, timeout=timeout)


STUDIES = [s.name for s in registry.studies()]
#: (argv, the program name the usage line must show)
ENTRY_POINTS = (
    [(["-m", f"studies.{name}"], f"python -m studies.{name}") for name in STUDIES]
    + [(["-m", "studies"], "python -m studies"),
       (["-m", "studies", "run", "step_load"], "python -m studies run step_load"),
       (["-m", "studies.check"], "python -m studies.check"),
       (["-m", "studies.settings"], "python -m studies.settings"),
       *[([f"benchmarks/{p.name}"], p.name) for p in sorted((REPO / "benchmarks").glob("*.py"))
         if not p.name.startswith("_")]]   # _common.py: shared helpers, not a script
)


def test_every_study_is_an_entry_point():
    assert len(STUDIES) >= 9 and {"step_load", "claims"} <= set(STUDIES)
    # every benchmark script is in ENTRY_POINTS (found by a glob), so each gets the --help test
    assert {"claims.py", "simulate.py", "sweep_poles.py"} <= {argv[0].split("/")[-1] for argv, _ in ENTRY_POINTS
                                                               if argv[0].startswith("benchmarks/")}


@pytest.mark.parametrize("argv,prog", [pytest.param(a, p, id=" ".join(a)) for a, p in ENTRY_POINTS])
def test_help_exits_0_with_a_usage_line(argv, prog, tmp_path):
    proc = _run(*argv, "--help", cwd=REPO)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.startswith(f"usage: {prog} "), proc.stdout[:300]
    assert "Traceback" not in proc.stderr
    assert len(proc.stdout.splitlines()) >= 4        # a description and the options, not just the usage line


@pytest.mark.pipeline          # slow lane: a real interpreter importing the whole stack, ~3 s
@pytest.mark.parametrize("argv,prog", [(["-m", "studies.step_load"], "python -m studies.step_load"),
                                       (["-m", "studies.settings"], "python -m studies.settings"),
                                       (["benchmarks/simulate.py"], "simulate.py")])
def test_help_in_a_real_interpreter(argv, prog):
    """The same, as a user types it: a fresh interpreter (the wiring of ``-m`` and of a script)."""
    proc = _subprocess(*argv, "--help")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.startswith(f"usage: {prog} ")


def test_check_without_a_results_directory_says_so():
    proc = _run("-m", "studies.check", "no/such/results")
    assert proc.returncode == 1 and proc.stderr.strip() == "no/such/results: no such results directory", proc.stderr
    proc = _run("-m", "studies.check")
    assert proc.returncode == 2 and "usage: python -m studies.check" in proc.stderr


def test_a_study_module_runs_that_study_into_a_results_directory(tmp_path):
    """``python -m studies.poles --configfile F --results DIR``: the declared outputs, nothing else,
    and the table is ``compute`` of the merged, validated config."""
    cfg = tmp_path / "my.yaml"
    cfg.write_text("battery: {Rs: 0.03}\n")
    results = tmp_path / "out"
    proc = _run("-m", "studies.poles", "--configfile", str(cfg), "--results", str(results))
    assert proc.returncode == 0, proc.stderr[-3000:]
    study = registry.get("poles")
    written = sorted(str(p.relative_to(results)) for p in results.rglob("*") if p.is_file())
    assert written == sorted(o.path for o in study.outputs.values())
    assert proc.stdout.split() == [str(results / o.path) for o in study.outputs.values()]
    config = settings.merged_config([cfg])
    p = settings.check_config(config)
    assert p.battery.Rs == 0.03
    expected = study.load().compute(p, study.settings(config))
    got = pd.read_csv(results / "tables" / "poles.csv")
    assert list(got.columns) == list(expected.columns)
    pd.testing.assert_frame_equal(got, expected.reset_index(drop=True), check_exact=False, rtol=1e-12)


@pytest.mark.pipeline          # slow lane: a real interpreter importing the whole stack, ~3 s
def test_python_m_studies_lists_and_runs(tmp_path):
    proc = _run("-m", "studies", "list")
    assert proc.returncode == 0
    assert [line.split()[0] for line in proc.stdout.splitlines()] == STUDIES
    results = tmp_path / "r"
    proc = _run("-m", "studies", "run", "energy_balance", "--results", str(results))
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert (results / "tables" / "energy_balance.csv").is_file()
    proc = _run("-m", "studies", "run", "nope")
    assert proc.returncode == 2 and "no study named 'nope'" in proc.stderr


@pytest.mark.parametrize("text,named", [
    ("battery: {Cth: -1.0}\n", "Invalid configuration: battery.Cth = -1.0: must be > 0"),
    ("battery:\n  Voc: 400.0\n   Rs: 0.1\n", "line 3, column 6: YAML syntax error"),
    ("- 1\n- 2\n", "must be a mapping"),
], ids=["bad value", "YAML syntax", "not a mapping"])
def test_a_study_module_rejects_bad_config_before_writing(tmp_path, text, named):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(text)
    results = tmp_path / "out"
    proc = _run("-m", "studies.step_load", "--configfile", str(cfg), "--results", str(results))
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("Invalid configuration: ") and named in lines[0], proc.stderr
    if "mapping" in named or "syntax" in named:
        assert str(cfg) in lines[0]
    assert not results.exists()


def test_the_paper_config_is_what_the_cli_starts_from():
    assert settings.PAPER_CONFIG == PAPER_YAML
    assert settings.merged_config([]) == yaml.safe_load(PAPER_YAML.read_text())
