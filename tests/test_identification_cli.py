"""python -m studies.identify: recovers the identifiable parameters of a synthetic file within their intervals,
flags the rest, and refuses bad files (naming the column and the row) with exit status 2, writing nothing."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from model.identification import powertrain_fit as ident
from studies import identification as st
from studies import identify as cli
from studies import settings
from studies.output import write_csv

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    """The study's measurement file (short record for speed), the true parameters and a start config 30 % off."""
    config = settings.merged_config([])
    p = settings.check_config(config)
    s = dict(config["studies"]["identification"], horizon_s=60.0)
    data, _ = st.synthesize(p, s)
    d = tmp_path_factory.mktemp("identify")
    path = d / "measurements.csv"
    write_csv(data, path)
    true = {**p.battery.to_mapping(), **p.drivetrain.to_mapping(), "SOC0": s["SOC0"]}

    def start_config(params=ident.PARAMETERS):
        """A config with the estimated parameters 30 % off the truth and the others true."""
        start = st.start_parameters(p, params, 1.3)
        cfg = d / f"start_{'_'.join(params)}.yaml"
        cfg.write_text(yaml.safe_dump({"battery": start.battery.to_mapping(),
                                       "drivetrain": start.drivetrain.to_mapping()}))
        return cfg

    return path, start_config, true, data


def _run(args, capsys):
    rc = cli.main([str(a) for a in args])
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_cli_recovers_every_parameter(synthetic, tmp_path, capsys):
    path, start_config, true, _ = synthetic
    out = tmp_path / "estimates.csv"
    rc, stdout, _ = _run([path, "--out", out, "--config", start_config()], capsys)
    assert rc == 0 and str(out) in stdout
    est = pd.read_csv(out)
    assert list(est.columns[:5]) == ["parameter", "estimate", "ci_low", "ci_high", "identifiable"]
    assert set(est["parameter"]) == set(ident.PARAMETERS) | {"SOC0"}
    assert est["identifiable"].all()
    truth = est["parameter"].map(true)
    assert ((est["ci_low"] <= truth) & (truth <= est["ci_high"])).all(), est[["parameter", "estimate", "ci_low",
                                                                             "ci_high"]]
    # the start was 30 % off: the estimates moved to within 2 % of the truth
    assert ((est["estimate"] / truth - 1).abs() < 0.02).all()


def test_cli_flags_what_the_signals_cannot_determine(synthetic, tmp_path, capsys):
    path, start_config, true, data = synthetic
    sub = tmp_path / "ia_wm.csv"
    data[["t_s", "Voc_V", "T_load_Nm", "ia_A", "wm_rad_s", "SOC"]].to_csv(sub, index=False)
    params = ("Rs", "Ra", "Kt", "Jeq", "Qnom_Ah")
    rc, stdout, err = _run([sub, "--config", start_config(params), "--params", ",".join(params)], capsys)
    assert rc == 0
    est = pd.read_csv(__import__("io").StringIO(stdout)).set_index("parameter")
    assert not est.loc["Rs", "identifiable"] and not est.loc["Ra", "identifiable"]
    assert est.loc[["Rs", "Ra"], "ci_low"].isna().all()
    for n in ("Kt", "Jeq", "Qnom_Ah"):
        assert est.loc[n, "identifiable"] and est.loc[n, "ci_low"] <= true[n] <= est.loc[n, "ci_high"], n
    assert "noise estimated" in err


def test_cli_known_sigma_and_help(synthetic, tmp_path, capsys):
    path, start_config, true, _ = synthetic
    out = tmp_path / "e.csv"
    rc, _, _ = _run([path, "--out", out, "--config", start_config(("Rs", "Rth", "Cth")), "--params", "Rs,Rth,Cth",
                     "--sigma", "Vterm_V=0.1,ia_A=0.5,wm_rad_s=0.1,SOC=1e-4"], capsys)
    assert rc == 0
    est = pd.read_csv(out).set_index("parameter")
    for n in ("Rs", "Rth", "Cth"):
        assert est.loc[n, "ci_low"] <= true[n] <= est.loc[n, "ci_high"]
    with pytest.raises(SystemExit) as e:
        cli.main(["--help"])
    assert e.value.code == 0
    assert "t_s, Voc_V, T_load_Nm" in capsys.readouterr().out


def _bad(tmp_path, text, name="bad.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


GOOD_HEAD = "t_s,Voc_V,T_load_Nm,wm_rad_s\n"


def _rows(n=12, t=None, wm=None):
    t = list(np.arange(n) * 0.01) if t is None else t
    wm = [395.0 + 0.01 * k for k in range(n)] if wm is None else wm
    return "".join(f"{a},400.0,20.0,{b}\n" for a, b in zip(t, wm))


@pytest.mark.parametrize("text, column, row, words", [
    ("t_s,Voc_V,wm_rad_s\n" + "".join(f"{k * 0.01},400,395\n" for k in range(12)), "T_load_Nm", None, "missing"),
    ("t_s,Voc_V,T_load_Nm\n" + "".join(f"{k * 0.01},400,20\n" for k in range(12)), None, None, "no measured signal"),
    ("ts,Voc_V,T_load_Nm,wm_rad_s\n" + _rows(), "t_s", None, "did you mean 'ts'"),
    (GOOD_HEAD + _rows(t=[0.0, 0.01, 0.02, 0.02, 0.04, 0.05, 0.06, 0.07, 0.08, 0.09, 0.1, 0.11]), "t_s", 4,
     "increase"),
    (GOOD_HEAD + _rows(t=[0.0, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.05, 0.08, 0.09, 0.1, 0.11]), "t_s", 8,
     "increase"),
    (GOOD_HEAD + _rows(wm=[395.0] * 5 + ["nan"] + [395.0] * 6), "wm_rad_s", 6, "NaN"),
    (GOOD_HEAD + _rows(wm=[395.0] * 2 + [""] + [395.0] * 9), "wm_rad_s", 3, "empty"),
    (GOOD_HEAD + _rows(wm=[395.0] * 9 + ["fast"] + [395.0] * 2), "wm_rad_s", 10, "not a finite number"),
    (GOOD_HEAD + _rows(n=5), None, None, "at least 10"),
    ("t_s,Voc_V,T_load_Nm,SOC\n" + "".join(f"{k * 0.01},400,20,{90 - k}\n" for k in range(12)), "SOC", 1,
     "not percent"),
    ("t_s,Voc_V,T_load_Nm,wm_rad_s\n" + "".join(f"{k * 0.01},{0 if k == 3 else 400},20,395\n" for k in range(12)),
     "Voc_V", 4, "> 0"),
    ("t_s,Voc_V,T_load_Nm,wm_rad_s,wm_rad_s\n" + "".join(f"{k * 0.01},400,20,395,1\n" for k in range(12)),
     "wm_rad_s", None, "appears 2 times"),
])
def test_bad_files(tmp_path, capsys, text, column, row, words):
    path = _bad(tmp_path, text)
    out = tmp_path / "est.csv"
    rc, stdout, err = _run([path, "--out", out], capsys)
    assert rc == 2
    assert not out.exists()
    assert err.startswith("error: ") and words in err
    if column is not None:
        assert f"column {column}" in err
    if row is not None:
        assert f"row {row} " in err or err.rstrip().endswith(f"row {row}") or f"row {row}:" in err
    assert len(err.strip().splitlines()) == 1


def test_bad_file_row_and_line_with_comments(tmp_path, capsys):
    # two comment lines and a header: data row 6 is line 9 of the file
    text = "# provenance\n# more\n" + GOOD_HEAD + _rows(wm=[395.0] * 5 + ["nan"] + [395.0] * 6)
    rc, _, err = _run([_bad(tmp_path, text), "--out", tmp_path / "e.csv"], capsys)
    assert rc == 2 and "column wm_rad_s, row 6 (line 9)" in err


@pytest.mark.parametrize("option, words", [
    (["--params", "Rs,Cht"], "did you mean 'Cth'"),
    (["--params", "Voc"], "Voc is an input"),
    (["--params", "Rs,Rs"], "named twice"),
    (["--sigma", "wm_rad_s=-1"], "positive"),
    (["--sigma", "ia=0.5"], "not a measured column"),
    (["--sigma", "Vterm_V=0.1"], "give every measured column"),
    (["--initial", "free"], "residuals for 12 unknowns"),      # 10 rows x 1 signal, 9 parameters + 3 states
])
def test_bad_options(tmp_path, capsys, option, words):
    path = _bad(tmp_path, GOOD_HEAD + _rows(n=10))
    out = tmp_path / "est.csv"
    rc, _, err = _run([path, "--out", out, *option], capsys)
    assert rc == 2 and not out.exists() and words in err, err
    assert len(err.strip().splitlines()) == 1


def test_bad_config_and_missing_file(tmp_path, capsys):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("battery: {Cth: -1.0}\n")
    path = _bad(tmp_path, GOOD_HEAD + _rows())
    out = tmp_path / "e.csv"
    rc, _, err = _run([path, "--out", out, "--config", cfg], capsys)
    assert rc == 2 and not out.exists() and "battery.Cth" in err
    rc, _, err = _run([tmp_path / "nope.csv", "--out", out], capsys)
    assert rc == 2 and not out.exists() and "no such file" in err


@pytest.mark.pipeline          # a fresh interpreter importing the whole stack: ~4 s
def test_module_entry_point_exit_status(tmp_path):
    """The real ``python -m studies.identify`` exits with status 2 on a bad file and writes nothing."""
    path = _bad(tmp_path, GOOD_HEAD + _rows(wm=[395.0] * 5 + ["nan"] + [395.0] * 6))
    out = tmp_path / "e.csv"
    proc = subprocess.run([sys.executable, "-m", "studies.identify", str(path), "--out", str(out)], cwd=REPO,
                          capture_output=True, text=True)
    assert proc.returncode == 2 and not out.exists()
    assert "column wm_rad_s, row 6" in proc.stderr
