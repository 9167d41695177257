"""The pipeline end to end: outputs, column contracts, wiring, single targets, user configs, report.

Uses the session fixture ``pipeline_results`` (one full ``snakemake`` run with config/paper.yaml
into a temporary results directory).
"""

from __future__ import annotations

import hashlib
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
import yaml

import model
from conftest import REPO, run_snakemake, snakemake_env

TABLE_COLUMNS = {
    "poles": ["model", "real", "imag", "natural_freq_rad_s", "damping_ratio", "time_constant_s", "mode"],
    "pole_migration": ["parameter", "value", "real", "imag", "damping_ratio", "mode"],
    "bode": ["model", "omega_rad_s", "magnitude_db", "phase_deg"],
    "bandwidth": ["model", "input", "output", "dc_gain", "bandwidth_rad_s", "bandwidth_hz"],
    "claims": ["id", "section", "claim", "test", "measured", "threshold", "verdict"],
    "step_load": ["initial_current_A", "peak_current_A", "final_current_A", "overshoot_pct", "settling_time_2pct_s",
                  "speed_drop_rad_s", "vterm_sag_V", "vc_change_V", "soc_change"],
    "regen": ["case", "peak_current_A", "battery_energy_J", "losses_J", "mechanical_energy_J"],
    "drivetrain_comparison": ["mode", "model", "real", "imag", "moved_by"],
    "energy_balance": ["study", "source_J", "Rth_J", "Rs_J", "Ra_J", "friction_J", "load_J", "delta_Cth_J",
                       "delta_La_J", "delta_Jeq_J", "residual_J", "relative_residual"],
    "startup": ["peak_current_A"],
}
FIGURES = ["poles", "drivetrain_comparison", "pole_migration", "step_load", "soc", "regen", "startup", "bode"]


def _digest(root):
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("table,columns", sorted(TABLE_COLUMNS.items()))
def test_every_table_exists_with_its_contract_columns(pipeline_results, table, columns):
    df = pd.read_csv(pipeline_results / "tables" / f"{table}.csv")
    assert len(df) > 0
    assert [c for c in columns if c not in df.columns] == []


def test_every_figure_and_log_exists(pipeline_results):
    for f in FIGURES:
        data = (pipeline_results / "figures" / f"{f}.png").read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, f
    for study in ("step_load", "regen", "startup"):
        assert (pipeline_results / "logs" / f"{study}.mcap").read_bytes()[:8] == b"\x89MCAP0\r\n"
        assert (pipeline_results / "logs" / f"{study}.rrd").stat().st_size > 1000
    assert (pipeline_results / "report.md").exists() and (pipeline_results / "manifest.json").exists()


def test_results_check_passes_as_a_plain_command(pipeline_results):
    proc = subprocess.run([sys.executable, "-m", "studies.check", str(pipeline_results)], cwd=REPO,
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    last = proc.stdout.strip().splitlines()[-1]
    assert last.endswith(" 0 failed") and "FAIL " not in proc.stdout
    assert "PASS  unified poles (paper Fig. 12" in proc.stdout


def test_pipeline_tables_equal_the_study_functions(pipeline_results, paper_config):
    """The Snakefile wires the studies to the config: each table equals a direct call."""
    from studies import bode, poles

    p = model.Parameters.from_config(paper_config)
    direct = poles.compute(p)
    written = pd.read_csv(pipeline_results / "tables" / "poles.csv")
    assert list(written["model"]) == list(direct["model"])
    np.testing.assert_array_equal(written["real"].to_numpy(), direct["real"].to_numpy())
    _, bw = bode.compute(p, paper_config["studies"]["bode"])
    np.testing.assert_array_equal(pd.read_csv(pipeline_results / "tables" / "bandwidth.csv")["bandwidth_rad_s"],
                                  bw["bandwidth_rad_s"])


def test_report_quotes_the_paper_next_to_reproduced_values(pipeline_results):
    text = (pipeline_results / "report.md").read_text()
    for figure in FIGURES:
        assert f"(figures/{figure}.png)" in text
    assert "0, -81.8535, -8.1532, -0.005" in text            # the paper's value (paper_values.yaml)
    assert "-81.8535, -8.1532, -0.0050, 0.0000" in text       # the reproduced value (poles.csv)
    assert "## 8. Claims audit" in text and "contradicted" in text


def test_one_target_builds_only_what_it_needs(tmp_path):
    results = tmp_path / "results"
    run_snakemake(results, str(results / "figures" / "bode.png"))
    made = sorted(str(p.relative_to(results)) for p in results.rglob("*") if p.is_file())
    assert made == ["figures/bode.png", "tables/bandwidth.csv", "tables/bode.csv"]


def test_a_users_parameter_file_writes_only_under_its_own_results(tmp_path, pipeline_results):
    before = _digest(pipeline_results)
    repo_before = subprocess.run(["git", "status", "--porcelain", "--ignored"], cwd=REPO, capture_output=True,
                                 text=True).stdout
    pack = {"battery": {"Voc": 360.0, "Rs": 0.06, "Rth": 0.03, "Cth": 5000.0, "Qnom_Ah": 60.0},
            "studies": {"step_load": {"horizon_s": 4.0}, "bode": {"points": 100}}}
    cfg = tmp_path / "my_pack.yaml"
    cfg.write_text(yaml.safe_dump(pack))
    results = tmp_path / "results" / "my_pack"
    # --configfile takes several values: targets first
    run_snakemake(results, str(results / "tables" / "poles.csv"), str(results / "tables" / "step_load.csv"),
                  "--configfile", str(cfg))
    poles = pd.read_csv(results / "tables" / "poles.csv")
    p = model.load_parameters(REPO / "config" / "paper.yaml").replace(Voc=360.0, Rs=0.06, Rth=0.03, Cth=5000.0,
                                                                        Qnom_Ah=60.0)
    expected = np.sort(np.linalg.eigvals(model.unified(p).A).real)
    np.testing.assert_allclose(np.sort(poles[poles["model"] == "unified"]["real"]), expected, rtol=1e-9, atol=1e-12)
    assert pd.read_csv(results / "tables" / "step_load.csv")["horizon_s"].eq(4.0).all()
    assert _digest(pipeline_results) == before
    repo_after = subprocess.run(["git", "status", "--porcelain", "--ignored"], cwd=REPO, capture_output=True,
                                text=True).stdout
    assert set(repo_after.splitlines()) - set(repo_before.splitlines()) <= {"!! .snakemake/"}


def test_snakemake_html_report_is_self_contained(pipeline_results, tmp_path):
    out = tmp_path / "report.html"
    proc = subprocess.run([sys.executable, "-m", "snakemake", "--config", f"results={pipeline_results}",
                           "--report", str(out)], cwd=REPO, env=snakemake_env(tmp_path), capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    html = out.read_text(errors="replace")
    assert len(html) > 100_000
    assert "Pole migration over Cth" in html          # a caption from studies/captions


def test_ci_runs_the_readme_test_command():
    readme = (REPO / "README.md").read_text()
    ci = (REPO / ".ci" / "run").read_text()
    block = readme.split("## Quickstart", 1)[1].split("```", 2)[1]
    commands = [line.strip() for line in block.strip().splitlines() if line.strip()]
    assert len(commands) == 2, commands
    assert "snakemake" in commands[0] and "pytest" in commands[1]
    assert commands[1] in [line.strip() for line in ci.splitlines()]
