"""The n-RC cell (model.identification.cell), its fit, and the battery_fit study against PyBaMM's shipped cell data.

- the n-RC equations (``model.core.subsystems.battery_rc_matrices``, which the cell is built from): the step
  response of n pairs from rest against its closed form, through ``model.core.simulate`` (the matrix
  exponential) and ``model.identification.cell.simulate_cell`` (the per-pair recurrence) on a uniform and a
  non-uniform grid; the paper formulation's one pair likewise;
- n = 1: ``model.identification.cell.simulate_cell`` is ``model.core.subsystems.nonlinear_battery`` with the Chen2020 OCV
  curve (Radau at 1e-9) to the integrator's tolerance;
- n = 2: the closed form against ``model.core.simulate`` of the same equations written as a ``StateSpace``;
- the fit recovers known parameters from noise-free synthetic data of the same model to ~1e-6;
- the study: the 2-RC fit is never worse than the 1-RC fit on the fitting cycle (nested models), and the
  held-out errors in the table are recomputed independently (``model.core.simulate`` of a ``StateSpace`` from
  the table's parameters);
- bad data files and settings: errors naming the file, column and row;
- (pybamm installed) regenerating ``data/pybamm/hwfet_spme.csv`` reproduces the committed file.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

import control as ct
import numpy as np
import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]
try:
    import model
except ImportError:  # running plain `pytest` without an installed project
    sys.path.insert(0, str(ROOT))
    import model
from model.identification.cell import affine_ocv, fit_cell, polynomial_ocv, simulate_cell
from model.core.subsystems import battery_rc_matrices, nonlinear_battery
from studies import battery_fit as bf
from studies.settings import ConfigError, load_ocv, load_parameters

CONFIG = ROOT / "config" / "paper.yaml"


@pytest.fixture(scope="module")
def p():
    return load_parameters(CONFIG)


def _profile(t: np.ndarray, seed: int = 1) -> np.ndarray:
    """A piecewise-constant current with discharge, charge and rest [A]."""
    rng = np.random.default_rng(seed)
    i = np.repeat(rng.uniform(-60.0, 100.0, size=t.size // 10 + 1), 10)[:t.size]
    i[rng.uniform(size=t.size) < 0.2] = 0.0
    return i


@pytest.mark.parametrize("grid", ["uniform", "nonuniform"])
def test_n_pairs_step_response_is_the_closed_form(grid):
    # a constant current I from rest: v_j = R_j I (1 - exp(-t / (R_j C_j))), SOC = SOC0 - I t / Qnom,
    # Vterm = Voc - sum_j v_j - Rs I (each pair is a first-order low-pass of I; the pairs do not interact)
    Rs, R, C, Q, Voc, I, soc0 = 0.03, [0.008, 0.013, 0.004], [2000.0, 8000.0, 150.0], 5.0 * 3600, 3.9, 7.5, 0.8
    t = np.arange(0.0, 600.0, 0.5)
    if grid == "nonuniform":
        t = np.cumsum(np.r_[0.0, np.random.default_rng(5).uniform(0.1, 2.0, 599)])
    tau = np.multiply(R, C)
    v = np.asarray(R)[None, :] * I * -np.expm1(-t[:, None] / tau[None, :])
    soc = soc0 - I * t / Q
    vterm = Voc - v.sum(axis=1) - Rs * I
    A, B, Cm, D = battery_rc_matrices(Rs, R, C, Q)
    assert A.shape == (4, 4) and B.shape == (4, 2) and Cm.shape == (5, 4) and D.shape == (5, 2)
    sim = model.simulate(ct.ss(A, B, Cm, D), t, np.column_stack([np.full(t.size, Voc), np.full(t.size, I)]),
                         np.r_[0.0, 0.0, 0.0, soc0])
    np.testing.assert_allclose(sim.y[:, :3], v, rtol=1e-12, atol=1e-12 * R[1] * I)
    np.testing.assert_allclose(sim.y[:, 3], soc, rtol=0, atol=1e-13)
    np.testing.assert_allclose(sim.y[:, 4], vterm, rtol=0, atol=1e-12 * Voc)
    r = simulate_cell(Rs, R, C, Q, t, np.full(t.size, I), lambda s: np.full(np.shape(s), Voc), soc0)
    np.testing.assert_allclose(r.v, v, rtol=1e-12, atol=1e-12 * R[1] * I)
    np.testing.assert_allclose(r.SOC, soc, rtol=0, atol=1e-13)
    np.testing.assert_allclose(r.Vterm, vterm, rtol=0, atol=1e-12 * Voc)


def test_paper_pair_step_response_is_the_closed_form(p):
    # the paper's node form: Vc starts at Voc and falls to Voc - Rth I with tau = Rth Cth; Vterm = Vc - Rs I
    b, I = p.battery, 40.0
    tau = b.Rth * b.Cth
    t = np.linspace(0.0, 5 * tau, 401)
    A, B, Cm, D = battery_rc_matrices(b.Rs, [b.Rth], [b.Cth], b.Qnom, "paper")
    sim = model.simulate(ct.ss(A, B, Cm, D), t, np.column_stack([np.full(t.size, b.Voc), np.full(t.size, I)]),
                         np.r_[b.Voc, 1.0])
    Vc = b.Voc + b.Rth * I * np.expm1(-t / tau)
    np.testing.assert_allclose(sim.y[:, 0], Vc, rtol=1e-12)
    np.testing.assert_allclose(sim.y[:, 2], Vc - b.Rs * I, rtol=1e-12)
    np.testing.assert_allclose(sim.y[:, 1], 1.0 - I * t / b.Qnom, rtol=0, atol=1e-13)
    with pytest.raises(ValueError, match="one RC pair"):
        battery_rc_matrices(b.Rs, [b.Rth, b.Rth], [b.Cth, b.Cth], b.Qnom, "paper")


def test_rc_matrices_build_a_batch_set_by_set():
    rng = np.random.default_rng(2)
    Rs, R1, R2, C1, C2, Q = (rng.uniform(0.5, 2.0, 5) * s for s in (0.03, 0.008, 0.013, 2000.0, 8000.0, 18000.0))
    batch = battery_rc_matrices(Rs, [R1, R2], [C1, C2], Q)
    for k in range(5):
        one = battery_rc_matrices(float(Rs[k]), [float(R1[k]), float(R2[k])], [float(C1[k]), float(C2[k])], float(Q[k]))
        for mb, m1 in zip(batch, one):
            np.testing.assert_array_equal(mb[k], m1)


def test_one_pair_with_ocv_curve_is_the_nonlinear_battery(p):
    cell = load_ocv(bf.CELL_OCV)
    b = p.battery
    pc = p.replace(Rs=0.03, Rth=0.016, Cth=2000.0, Qnom_Ah=5.0)   # one Chen2020-sized cell, tau 32 s
    t = np.arange(0.0, 600.0, 1.0)
    i = _profile(t) / 40.0
    sim = model.simulate(nonlinear_battery(pc, "thevenin", ocv=cell), t, i[:, None], np.array([0.0, 0.7]))
    c = pc.battery
    r = simulate_cell(c.Rs, [c.Rth], [c.Cth], c.Qnom, t, i, cell, 0.7)
    assert b.Rs != c.Rs                                   # the replaced parameters are the ones simulated
    assert np.max(np.abs(r.SOC - sim["SOC"])) <= 1e-9
    assert np.max(np.abs(r.OCV - sim["OCV"])) <= 1e-8
    assert np.max(np.abs(r.Vterm - sim["Vterm"])) <= 1e-7


def _ss(Rs, R, C, Qnom, E0, E1, soc0):
    """The n-RC cell as a StateSpace: states [v_1..v_n, SOC], inputs [i, 1], output Vterm."""
    n = len(R)
    A = np.zeros((n + 1, n + 1))
    B = np.zeros((n + 1, 2))
    for j in range(n):
        A[j, j] = -1.0 / (R[j] * C[j])
        B[j, 0] = 1.0 / C[j]
    B[n, 0] = -1.0 / Qnom
    Cm = np.r_[-np.ones(n), E1][None, :]
    D = np.array([[-Rs, E0 - E1 * soc0]])
    return ct.ss(A, B, Cm, D)


def test_two_pairs_closed_form_is_the_exact_zoh(p):
    t = np.arange(0.0, 1200.0, 1.0)
    i = _profile(t, seed=7) / 40.0
    Rs, R, C, Q, E0, E1 = 0.03, [0.008, 0.013], [2000.0, 8000.0], 5.0 * 3600, 3.95, 1.0
    r = simulate_cell(Rs, R, C, Q, t, i, affine_ocv(E0, E1, 0.7), 0.7)
    sim = model.simulate(_ss(Rs, R, C, Q, E0, E1, 0.7), t, np.column_stack([i, np.ones(t.size)]),
                         np.r_[0.0, 0.0, 0.7])
    assert np.max(np.abs(r.Vterm - sim.y[:, 0])) <= 1e-12


@pytest.fixture(scope="module")
def udds():
    return bf.load_peer(bf.DATA / "udds_dfn.csv")


@pytest.mark.parametrize("n,ocv,truth", [
    (1, "affine", {"E0": 3.95, "E1": 1.0, "Rs": 0.03, "Rth": 0.016, "Cth": 2000.0}),
    (2, "affine", {"E0": 3.95, "E1": 1.0, "Rs": 0.03, "R1": 0.008, "C1": 2000.0, "R2": 0.013, "C2": 8000.0}),
    (1, "quadratic", {"E0": 3.95, "E1": 1.0, "E2": -3.0, "Rs": 0.03, "Rth": 0.016, "Cth": 2000.0}),
])
def test_fit_recovers_known_parameters_from_noise_free_data(udds, n, ocv, truth):
    t, i = udds["t_s"].to_numpy(), udds["I_A"].to_numpy()
    Q = 5.153 * 3600
    m = 3 if ocv == "quadratic" else 2
    th = list(truth.values())
    V = simulate_cell(th[m], th[m + 1::2], th[m + 2::2], Q, t, i, polynomial_ocv(th[:m], 0.7), 0.7).Vterm
    prev = fit_cell(t, i, V, 1, Q, 0.7, ocv=ocv, sigma=1e-6) if n == 2 else None
    # noise-free data: the residual variance is rounding; sigma = 1 uV stands in for a sensor's noise so the
    # intervals (and model.identification.identify's linearisation check on them) are about a real scale
    f = fit_cell(t, i, V, n, Q, 0.7, ocv=ocv, start=prev, sigma=1e-6).fit
    assert f.names == tuple(truth)
    rel = np.abs(f.estimate / np.array(th) - 1.0)
    assert np.max(rel) <= 1e-6, dict(zip(f.names, rel))
    assert f.residual_rms <= 1e-9
    assert np.all(f.identifiable)


@pytest.fixture(scope="module")
def study():
    from studies.settings import merged_config, check_config

    config = merged_config([CONFIG])
    check_config(config)
    s = dict(bf.STUDY.settings(config))
    table, runs = bf.compute(None, s)
    return s, table, runs


def _rows(table, **kw):
    m = np.ones(len(table), bool)
    for k, v in kw.items():
        m &= table[k].to_numpy() == v
    return table[m]


def test_second_pair_never_worse_on_the_fitting_cycle(study):
    s, table, _ = study
    for peer in s["peers"]:
        for ocv in s["ocv_models"]:
            err = _rows(table, peer=peer, ocv=ocv, kind="error", quantity="rms_error",
                        cycle=s["fit_cycle"]).set_index("n_rc")["value"]
            assert err[2] <= err[1]
            gain = _rows(table, peer=peer, ocv=ocv, kind="gain", quantity="rms_error_reduction", cycle=s["fit_cycle"])
            assert float(gain["value"].iloc[0]) == pytest.approx(100 * (1 - err[2] / err[1]), rel=1e-12)


def _rc_ss(R, C, Qnom):
    """The cell's linear part as a StateSpace: states [v_1..v_n, SOC], input i, outputs [SOC, sum v]."""
    n = len(R)
    A = np.diag(np.r_[[-1.0 / (r * c) for r, c in zip(R, C)], 0.0])
    B = np.r_[[1.0 / c for c in C], -1.0 / Qnom][:, None]
    Cm = np.vstack([np.r_[np.zeros(n), 1.0], np.r_[np.ones(n), 0.0]])
    return ct.ss(A, B, Cm, np.zeros((2, 1)))


def test_held_out_errors_are_what_the_table_says(study):
    """Recompute from the table's parameters with a different simulator (model.core.simulate of the linear part,
    the OCV polynomial applied to its SOC)."""
    s, table, _ = study
    hc, fc = s["held_out_cycle"], s["fit_cycle"]
    checked = 0
    for peer in s["peers"]:
        fd = pd.read_csv(bf.DATA / f"{fc}_{peer}.csv")
        hd = pd.read_csv(bf.DATA / f"{hc}_{peer}.csv")
        Q = 3600 * (fd["Q_Ah"].iloc[-1] - fd["Q_Ah"].iloc[0]) / (fd["SOC"].iloc[0] - fd["SOC"].iloc[-1])
        soc_ref = fd["SOC"].iloc[0]
        for ocv in s["ocv_models"]:
            for n in s["rc_pairs"]:
                par = _rows(table, peer=peer, ocv=ocv, n_rc=n, kind="parameter").set_index("quantity")["value"]
                R = [par["Rth"]] if n == 1 else [par[f"R{j}"] for j in range(1, n + 1)]
                C = [par["Cth"]] if n == 1 else [par[f"C{j}"] for j in range(1, n + 1)]
                t, i = hd["t_s"].to_numpy(), hd["I_A"].to_numpy()
                sim = model.simulate(_rc_ss(R, C, Q), t, i[:, None], np.r_[np.zeros(n), hd["SOC"].iloc[0]])
                x = sim.y[:, 0] - soc_ref
                E = par["E0"] + par["E1"] * x + (par["E2"] * x ** 2 if "E2" in par else 0.0)
                e = E - sim.y[:, 1] - par["Rs"] * i - hd["V_V"].to_numpy()
                err = _rows(table, peer=peer, ocv=ocv, n_rc=n, kind="error", cycle=hc).set_index("quantity")["value"]
                # the table's parameters are the fit's to 15 digits: the recomputed errors agree to ~1e-9
                assert np.sqrt(np.mean(e ** 2)) == pytest.approx(err["rms_error"], rel=1e-6, abs=1e-10)
                assert np.max(np.abs(e)) == pytest.approx(err["peak_error"], rel=1e-6, abs=1e-10)
                # and the held-out cycle is a real test: its error exceeds the fitting cycle's
                fit_err = _rows(table, peer=peer, ocv=ocv, n_rc=n, kind="error", cycle=fc,
                                quantity="rms_error")["value"].iloc[0]
                assert err["rms_error"] > fit_err
                checked += 1
    assert checked == len(s["peers"]) * len(s["ocv_models"]) * len(s["rc_pairs"])


def test_table_contract(study):
    s, table, _ = study
    par = table[table["kind"] == "parameter"]
    ident = par["identifiable"].astype(str).str.lower() == "true"
    # the paper's one-pair cell is determined by this data, every parameter of it
    one = par[(par["n_rc"] == 1) & (par["ocv"] == "affine")]
    assert (one["identifiable"].astype(str).str.lower() == "true").all()
    # an identifiable parameter has an interval around its value; any other has none, and a reason
    ok = par[ident]
    assert (ok["ci_low"] < ok["value"]).all() and (ok["value"] < ok["ci_high"]).all()
    assert ok["reason"].isna().all()
    bad = par[~ident]
    assert bad["ci_low"].isna().all() and bad["ci_high"].isna().all()
    assert (bad["reason"].astype(str).str.len() > 0).all()
    chen = load_ocv(bf.CELL_OCV)
    e0 = par[par["quantity"] == "E0"]
    assert np.allclose(e0["chen2020"], float(chen(0.7)), rtol=1e-12)
    assert np.allclose(par[par["quantity"] == "E1"]["chen2020"], float(chen.slope(0.7)), rtol=1e-12)
    # the fitted OCV intercept is within 1 mV of PyBaMM's OCV at the start of the cycle
    assert np.all(np.abs(e0["value"] - e0["chen2020"]) < 1e-3)


def test_intervals_account_for_the_residual_correlation(study):
    """ci_low/ci_high are the sandwich intervals of model.identification.correlated; the white-residual ones are
    kept beside them and lie inside; the effective sample size is the fitting residuals' N / tau."""
    from model.identification.correlated import integrated_time

    s, table, runs = study
    par = table[(table["kind"] == "parameter") & (table["identifiable"].astype(str).str.lower() == "true")]
    assert (par["ci_method"] == bf.CI_METHOD).all()
    assert (par["ci_low"] < par["ci_low_white"]).all() and (par["ci_high_white"] < par["ci_high"]).all()
    assert (par["ci_inflation"] > 1.5).all()              # residual lag-1 autocorrelation 0.7-0.9: much wider
    # each end moves out by the inflation factor in the search coordinate (ln theta; E2 linear)
    lin = par["quantity"] == "E2"
    for a, b in (("ci_high", "ci_high_white"), ("ci_low", "ci_low_white")):
        k = np.where(lin, (par[a] - par["value"]) / (par[b] - par["value"]),
                     np.log(par[a] / par["value"]) / np.log(par[b] / par["value"]))
        np.testing.assert_allclose(k, par["ci_inflation"], rtol=1e-9)
    fd = runs[s["peers"][0]]["fit_data"]
    for n in s["rc_pairs"]:
        cf, _ = runs[s["peers"][0]][(s["ocv_models"][0], n)]
        tau, _ = integrated_time(cf.response.Vterm - fd["V_V"].to_numpy())
        rows = par[(par["peer"] == s["peers"][0]) & (par["ocv"] == s["ocv_models"][0]) & (par["n_rc"] == n)]
        np.testing.assert_allclose(rows["n_eff"], len(fd) / tau, rtol=1e-9)
        assert 5 < len(fd) / tau < len(fd) / 10           # tens of effective samples of 1369
    # the white interval of the 1-RC E0 misses PyBaMM's OCV at SOC0; the corrected one contains it
    e0 = par[(par["quantity"] == "E0") & (par["n_rc"] == 1) & (par["ocv"] == "affine")]
    assert len(e0) and ((e0["ci_high_white"] < e0["chen2020"]) | (e0["chen2020"] < e0["ci_low_white"])).all()
    assert ((e0["ci_low"] <= e0["chen2020"]) & (e0["chen2020"] <= e0["ci_high"])).all()


def test_quadratic_ocv_fits_better_and_extrapolates_worse(study):
    """The judgement call behind the affine OCV (docs/battery_fit.md): over UDDS's 1 % of SOC the quadratic
    term is set by the dynamics the pairs miss -- the wrong sign against PyBaMM's own OCV curvature -- so it
    lowers the fitting error and raises the held-out one."""
    s, table, _ = study
    fc, hc = s["fit_cycle"], s["held_out_cycle"]
    for peer in s["peers"]:
        for n in s["rc_pairs"]:
            rms = {(o, c): _rows(table, peer=peer, ocv=o, n_rc=n, kind="error", quantity="rms_error",
                                 cycle=c)["value"].iloc[0] for o in ("affine", "quadratic") for c in (fc, hc)}
            assert rms[("quadratic", fc)] <= rms[("affine", fc)]
            assert rms[("quadratic", hc)] > rms[("affine", hc)]
            e2 = _rows(table, peer=peer, ocv="quadratic", n_rc=n, quantity="E2").iloc[0]
            assert np.sign(e2["value"]) != np.sign(e2["chen2020"])


def test_docs_results_table_is_the_computed_one(study):
    s, table, _ = study
    text = (ROOT / "docs" / "battery_fit.md").read_text()
    rows = [ln for ln in text.splitlines() if ln.startswith("| ") and ln.count("|") == 7 and "---" not in ln
            and not ln.startswith("| peer")]
    assert len(rows) == len(s["peers"]) * len(s["ocv_models"]) * len(s["rc_pairs"]) * 2
    for ln in rows:
        peer, ocv, n, cyc, rms, peak = [c.strip() for c in ln.strip("|").split("|")]
        err = _rows(table, peer=peer, ocv=ocv, n_rc=int(n), kind="error", cycle=cyc).set_index("quantity")["value"]
        assert rms == f"{1e3 * err['rms_error']:.2f}" and peak == f"{1e3 * err['peak_error']:.2f}", ln


def _write(tmp_path, df, name="bad.csv"):
    path = tmp_path / name
    df.to_csv(path, index=False)
    return path


def test_bad_data_files_name_the_column_and_row(tmp_path, udds):
    df = udds.head(50).copy()
    with pytest.raises(ConfigError, match="missing \\['OCV_V'\\]"):
        bf.load_peer(_write(tmp_path, df.drop(columns="OCV_V")))
    bad = df.copy()
    bad.loc[7, "V_V"] = np.nan
    with pytest.raises(ConfigError, match="column V_V, row 8"):
        bf.load_peer(_write(tmp_path, bad))
    bad = df.copy()
    bad.loc[12, "t_s"] = bad.loc[11, "t_s"]
    with pytest.raises(ConfigError, match="column t_s, row 13"):
        bf.load_peer(_write(tmp_path, bad))
    with pytest.raises(ConfigError, match="missing: regenerate"):
        bf.load_peer(tmp_path / "nope.csv")


def test_bad_settings():
    s = {"peers": ["dfn"], "fit_cycle": "udds", "held_out_cycle": "udds", "rc_pairs": [1, 2],
         "ocv_models": ["affine"], "level": 0.95}
    with pytest.raises(ConfigError, match="held_out_cycle"):
        bf.check_settings(s)
    with pytest.raises(ConfigError, match="rc_pairs"):
        bf.check_settings({**s, "held_out_cycle": "hwfet", "rc_pairs": [1, 1]})
    # the pipeline's config check (studies.settings.check_config) applies the same rule, and the schema the rest
    from studies.settings import check_config, merged_config

    config = merged_config([CONFIG])
    config["studies"]["battery_fit"]["held_out_cycle"] = "udds"
    with pytest.raises(ConfigError, match="studies.battery_fit.held_out_cycle"):
        check_config(config)
    config = merged_config([CONFIG])
    config["studies"]["battery_fit"]["peers"] = ["p2d"]
    with pytest.raises(ConfigError, match="p2d"):
        check_config(config)


def _tool():
    spec = importlib.util.spec_from_file_location("generate_pybamm_cell", ROOT / "tools" / "generate_pybamm_cell.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.pipeline          # slow lane: PyBaMM solves the cell again, ~6 s
def test_regenerated_pybamm_file_matches_the_committed_one():
    os.environ.setdefault("PYBAMM_DISABLE_TELEMETRY", "true")
    pytest.importorskip("pybamm")
    tool = _tool()
    files = tool.build(only=["hwfet_spme"])
    assert list(files) == ["data/pybamm/hwfet_spme.csv"]
    assert tool.compare(files, ROOT) == []


def test_report_section_prints_the_tables_numbers(study):
    from studies.settings import merged_config

    s, table, _ = study
    config = merged_config([CONFIG])
    lines = bf.report_section({"battery_fit": table}, {"config": config})
    text = "\n".join(lines)
    assert lines[0].startswith("## Battery fit")          # numbered by the report (studies.registry.section_numbers)
    row = _rows(table, peer=s["peers"][0], ocv="affine", n_rc=1, kind="error", quantity="rms_error",
                cycle=s["held_out_cycle"])
    assert f"{1e3 * float(row['value'].iloc[0]):.4g}" in text
    flagged = table[(table["kind"] == "parameter") & (table["identifiable"].astype(str).str.lower() == "false")]
    for r in flagged.itertuples():                        # every parameter without an interval is named, with why
        assert f"{r.peer} {r.ocv} {r.n_rc} RC {r.quantity}: {r.reason}" in text


def test_permuting_the_pairs_moves_every_per_parameter_field():
    """model.identification.cell._permute (pairs put in increasing time constant) must move every per-parameter array of the
    Fit, not drop or leave any (linearity was dropped: an empty array after the permutation)."""
    import dataclasses

    from model.identification.cell import _permute
    from model.identification.identify import fit

    x = np.linspace(0.0, 1.0, 50)
    y = 1.0 + 2.0 * x + 3.0 * x ** 2 + 4.0 * x ** 3 + 0.01 * np.random.default_rng(0).standard_normal(x.size)
    f = fit(lambda th: y - (th[0] + th[1] * x + th[2] * x ** 2 + th[3] * x ** 3), ["a", "b", "c", "d"],
            [1.0, 1.0, 1.0, 1.0], log_scale=False, max_rel_halfwidth=None)
    perm = np.array([0, 1, 3, 2])
    g = _permute(f, perm)
    for fld in dataclasses.fields(f):
        a, b = getattr(f, fld.name), getattr(g, fld.name)
        if fld.name == "names":
            assert b == a
        elif fld.name == "covariance":
            np.testing.assert_array_equal(b, np.asarray(a)[np.ix_(perm, perm)])
        elif fld.name in ("singular_values", "residuals"):
            np.testing.assert_array_equal(b, a)
        elif fld.name == "jacobian":                      # residuals x parameters: its columns move
            np.testing.assert_array_equal(b, np.asarray(a)[:, perm])
        elif isinstance(a, (np.ndarray, tuple)) and len(a) == len(f.names):
            assert len(b) == len(a), fld.name
            assert list(np.asarray(b)) == list(np.asarray(a)[perm]), fld.name
