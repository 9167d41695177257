"""Shared fixtures: the paper's parameter set (paper Section 5.3) as loaded by the project."""

from __future__ import annotations

import pathlib

import pytest
import yaml

import model

REPO = pathlib.Path(__file__).resolve().parents[1]
PAPER_YAML = REPO / "config" / "paper.yaml"


@pytest.fixture(scope="session")
def paper_params() -> model.Parameters:
    """``model.load_parameters(config/paper.yaml)`` (immutable, so shared by the session)."""
    return model.load_parameters(PAPER_YAML)


@pytest.fixture
def paper_config() -> dict:
    """The raw YAML mapping of config/paper.yaml, a fresh copy per test (tests may mutate it)."""
    with open(PAPER_YAML) as f:
        return yaml.safe_load(f)


def snakemake_env(tmp: pathlib.Path) -> dict:
    """Environment for a Snakemake subprocess: rerun's config and caches kept out of ``~``."""
    import os

    env = dict(os.environ)
    for var in ("XDG_CONFIG_HOME", "XDG_CACHE_HOME", "XDG_DATA_HOME"):
        env[var] = str(tmp / var.lower())
    env["MPLBACKEND"] = "Agg"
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
    """One full pipeline run with the paper's config into a temporary results directory (shared)."""
    results = tmp_path_factory.mktemp("pipeline") / "results"
    run_snakemake(results)
    return results
