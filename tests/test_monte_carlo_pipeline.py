"""The Monte Carlo study through Snakemake: shard jobs over a wildcard, merged bit-identically
whatever the shard count, and its jobs' resources in the SLURM profile."""

from __future__ import annotations

import subprocess
import sys

import pytest
import yaml

from conftest import REPO, run_snakemake, snakemake_env
from studies import monte_carlo as mc

pytestmark = pytest.mark.pipeline


def _run(tmp_path, name: str, shards: int):
    cfg = tmp_path / f"{name}.yaml"
    cfg.write_text(yaml.safe_dump({"studies": {"monte_carlo": {"samples": 3 * mc.BLOCK + 100, "shards": shards}}}))
    results = tmp_path / name / "results"
    run_snakemake(results, "monte_carlo", "--configfile", "config/paper.yaml", str(cfg))
    return results


def test_pipeline_shards_merge_to_the_same_bytes(tmp_path):
    one, four = _run(tmp_path, "one", 1), _run(tmp_path, "four", 4)
    assert sorted(p.name for p in (four / ".pipeline" / "shards" / "monte_carlo" / "4").iterdir()) == \
        ["0.npy", "1.npy", "2.npy", "3.npy"]
    assert len(list((four / ".pipeline" / "logs" / "shards").glob("monte_carlo_4_*.log"))) == 4
    for o in mc.STUDY.outputs.values():
        assert (one / o.path).read_bytes() == (four / o.path).read_bytes(), o.path


def test_slurm_profile_gives_the_shard_jobs_their_resources(tmp_path):
    pytest.importorskip("snakemake_executor_plugin_slurm")
    profile = yaml.safe_load((REPO / "profiles" / "slurm" / "config.yaml").read_text())
    cfg = tmp_path / "big.yaml"
    cfg.write_text((REPO / "config" / "monte_carlo_1e8.yaml").read_text())
    cmd = [sys.executable, "-m", "snakemake", "monte_carlo", "--profile", "profiles/slurm", "-n", "--configfile",
           "config/paper.yaml", str(cfg), "--config", f"results={tmp_path / 'results'}"]
    proc = subprocess.run(cmd, cwd=REPO, env=snakemake_env(tmp_path), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    text = proc.stdout + proc.stderr
    shard_blocks = [b for b in text.split("\nrule ")[1:] if b.startswith("monte_carlo_shard:")]
    assert len(shard_blocks) == 400                      # one job per shard of the 1e8 config
    want = profile["set-resources"]["monte_carlo_shard"]
    res = [line for line in shard_blocks[0].splitlines() if line.strip().startswith("resources:")][0]
    got = dict(kv.split("=", 1) for kv in res.split(":", 1)[1].strip().split(", "))
    for key, value in want.items():
        assert got[key] == str(value), (key, got)
