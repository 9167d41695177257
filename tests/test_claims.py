"""Tests of studies.claims (the package: one module per paper section, studies/claims/shared.py for
the thresholds, the Claim record and the context): the table's contract, the verdicts at the
paper's parameters with the numbers behind them recomputed independently (numpy on the paper's
Fig. 3 matrices, scipy), the flip of every parameter-dependent verdict on a parameter set that
makes the opposite true, and the paper-vs-Thevenin rows that must differ.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from pathlib import Path

import control as ct
import numpy as np
import pandas as pd
import pytest

import model
from conftest import assert_equal_to_rounding, fig3_matrices
from model.modes import ORIGIN_TOL, drivetrain_damping_ratio, modal_split
from studies import claims, common, regen
from studies.claims import section_6_2, section_6_3
from studies.claims.shared import Claim, Context, b_entry

ROOT = Path(__file__).resolve().parents[1]
CONFIG = common.load_config(ROOT / "config" / "paper.yaml")
SETTINGS = CONFIG["studies"]
P = common.parameters(CONFIG)

REQUIRED_IDS = {
    "6.2-a", "6.2-b", "6.2-c", "6.2-d", "6.2-e", "6.2-f", "6.3-a", "6.3-b", "6.4.1-a", "6.4.1-b",
    "6.4.2-a", "6.4.2-b", "6.4.2-c", "6.4.3-a", "6.4.3-b", "6.4.3-c", "6.4.3-d", "6.4.3-e",
    "6.4.4-a", "6.4.4-b", "6.4.4-c", "6.4.5-a", "6.4.5-b", "8.1-a",
}
#: claims whose reading depends on Vc's meaning or on Voc as an input: one row per formulation
#: (6.3-b also has a "both" row: do the two formulations agree on the bandwidth?)
PER_FORMULATION = {"6.2-c", "6.2-d", "6.3-b", "6.4.4-a"}

R, PARTLY, X, NT = claims.REPRODUCED, claims.PARTLY, claims.CONTRADICTED, claims.NOT_TESTABLE

#: verdicts at the paper's Section 5.3 parameters
PAPER_VERDICTS = {
    ("6.2-a", "both"): R, ("6.2-b", "both"): X,
    ("6.2-c", "paper"): X, ("6.2-c", "thevenin"): X,
    ("6.2-d", "paper"): R, ("6.2-d", "thevenin"): R,
    ("6.2-e", "both"): R, ("6.2-f", "both"): R,
    ("6.3-a", "both"): R, ("6.3-b", "paper"): R, ("6.3-b", "thevenin"): R, ("6.3-b", "both"): PARTLY,
    ("6.4.1-a", "both"): R, ("6.4.1-b", "both"): X, ("6.4.1-c", "both"): NT,
    ("6.4.2-a", "both"): R, ("6.4.2-b", "both"): R, ("6.4.2-c", "both"): X,
    ("6.4.3-a", "both"): R, ("6.4.3-b", "both"): PARTLY, ("6.4.3-c", "both"): X,
    ("6.4.3-d", "both"): X, ("6.4.3-e", "both"): X,
    ("6.4.4-a", "paper"): R, ("6.4.4-a", "thevenin"): R, ("6.4.4-b", "both"): X,
    ("6.4.4-c", "both"): PARTLY,
    ("6.4.5-a", "both"): PARTLY, ("6.4.5-b", "both"): X, ("6.4.5-c", "both"): NT,
    ("8.1-a", "both"): X,
}

#: parameter sets that make the opposite of a paper-parameter verdict true
SETS = {
    # strongly underdamped drivetrain pair, kept in the unified model (the battery adds ~nothing)
    "underdamped": dict(Rs=0.0, Ra=0.005, Beq=0.0),
    # a fast RC pair (Rth Cth = 2 ms): Vc follows the current, Voc reaches the motor at once
    "fast_rc": dict(Cth=0.1),
    # RC corner (10 rad/s) between the drivetrain modes: the formulations agree on the bandwidth, and a
    # higher Rth lowers the drivetrain pair's damping (its RC pair acts as an inductance-like lag)
    "rc_near_drivetrain": dict(Rs=0.0, Rth=0.05, Cth=2.0),
    # a large, fast RC pair (Rth = 2 Ohm, Cth = 3 F): in the Thevenin formulation wm follows a Voc step fast
    # through Cth, then slowly through Rth; the -3 dB point sits at the slow corner, 12x below 1/t63
    "split_rc": dict(Rth=2.0, Cth=3.0),
    # mechanical decay (Beq/Jeq) faster than the electrical one (R/La): a series resistance then lowers the
    # pair's damping (b^2 > ab + 2c), and with a fast RC pair so does Rth
    "friction_dominated": dict(La=0.1, Beq=100.0, Cth=10.0),
    # La-Cth ringing: a drivetrain that is overdamped alone oscillates once the RC pair is added (and
    # its slowest drivetrain pole is slower and less damped than without the battery)
    "lc_ringing": dict(Ra=0.005, Rs=0.0, Beq=100.0, Cth=0.1, Rth=1.0),
    # moderately damped drivetrain (zeta ~ 0.5) whose overshoot grows with Rth
    "overshoot_rth": dict(Cth=400.0, Ra=0.01, Rs=0.0, Beq=0.0, La=0.0007, Jeq=7.0),
    # heavy friction: the drive draws >1 kA at rest-speed, regen torque does not reverse the current
    "friction": dict(Beq=5.0),
    # huge inertia and a tiny capacity: nothing settles in 4 s, SOC moves a lot
    "slow_small": dict(Jeq=1000.0, Qnom_Ah=0.01),
    # a lossy battery: the quadratic Joule term makes the energy asymmetry large
    "lossy": dict(Rs=0.5),
}

FLIPS = [
    # (set, id, formulation, verdict there)
    ("slow_small", "6.2-a", "both", X),
    ("friction", "6.2-a", "both", X),
    ("underdamped", "6.2-b", "both", R),
    ("fast_rc", "6.2-c", "paper", R),
    ("fast_rc", "6.2-c", "thevenin", R),
    ("fast_rc", "6.2-d", "paper", X),
    ("fast_rc", "6.2-d", "thevenin", X),
    ("slow_small", "6.2-f", "both", X),
    ("lc_ringing", "6.3-b", "paper", X),
    ("split_rc", "6.3-b", "thevenin", X),
    ("fast_rc", "6.3-b", "both", R),
    ("rc_near_drivetrain", "6.3-b", "both", R),
    ("underdamped", "6.4.1-a", "both", X),
    ("fast_rc", "6.4.1-b", "both", R),
    ("underdamped", "6.4.2-a", "both", X),
    ("slow_small", "6.4.2-a", "both", PARTLY),
    ("fast_rc", "6.4.2-b", "both", X),
    ("lc_ringing", "6.4.2-c", "both", R),
    ("underdamped", "6.4.2-c", "both", PARTLY),
    ("rc_near_drivetrain", "6.4.3-b", "both", R),
    ("rc_near_drivetrain", "6.4.3-c", "both", R),
    ("lc_ringing", "6.4.3-c", "both", R),
    ("friction_dominated", "6.4.3-d", "both", R),
    ("lc_ringing", "6.4.3-d", "both", PARTLY),
    ("overshoot_rth", "6.4.3-e", "both", PARTLY),
    ("friction", "6.4.4-a", "paper", PARTLY),
    ("friction", "6.4.4-a", "thevenin", PARTLY),
    ("lossy", "6.4.4-c", "both", R),
    ("underdamped", "6.4.4-c", "both", X),
    ("lc_ringing", "6.4.5-a", "both", R),
    ("underdamped", "6.4.5-a", "both", X),
    ("lc_ringing", "6.4.5-b", "both", PARTLY),
    ("underdamped", "8.1-a", "both", R),
    ("rc_near_drivetrain", "8.1-a", "both", PARTLY),
]


@functools.lru_cache(maxsize=None)
def _table(name: str) -> pd.DataFrame:
    p = P if name == "paper" else P.replace(**SETS[name])
    return claims.compute(p, SETTINGS)


def _row(df: pd.DataFrame, id: str, formulation: str = "both") -> pd.Series:
    sel = df[(df["id"] == id) & (df["formulation"] == formulation)]
    assert len(sel) == 1, (id, formulation, len(sel))
    return sel.iloc[0]


def _paper_A(p: model.Parameters) -> np.ndarray:
    """The paper's Fig. 3 state matrix: the hand-written oracle of tests/conftest.py."""
    return fig3_matrices(p, "paper")[0]


# ---------------------------------------------------------------------------- contract
def _check_numbers(df: pd.DataFrame) -> None:
    """No inf anywhere; measured/threshold blank exactly for "not testable"."""
    num = df[["measured", "threshold"]].to_numpy(float)
    assert not np.isinf(num).any()
    testable = (df["verdict"] != NT).to_numpy()
    assert np.isfinite(num[testable]).all(), "measured/threshold blank only for 'not testable'"
    assert np.isnan(num[~testable]).all()


def test_table_contract():
    df = _table("paper")
    assert list(df.columns) == claims.COLUMNS
    assert REQUIRED_IDS <= set(df["id"])
    assert set(df["verdict"]) <= set(claims.VERDICTS)
    assert set(df["formulation"]) <= {"paper", "thevenin", "both"}
    assert not df.duplicated(["id", "formulation"]).any()
    for cid in PER_FORMULATION:
        expected = {"paper", "thevenin", "both"} if cid == "6.3-b" else {"paper", "thevenin"}
        assert set(df.loc[df["id"] == cid, "formulation"]) == expected, cid
    num = df[["measured", "threshold"]].to_numpy(float)
    assert not np.isinf(num).any()
    testable = (df["verdict"] != NT).to_numpy()
    assert np.isfinite(num[testable]).all(), "measured/threshold blank only for 'not testable'"
    assert np.isnan(num[~testable]).all()
    for col in ("claim", "test", "evidence"):
        assert df[col].map(lambda s: isinstance(s, str) and len(s) > 10).all(), col
    assert df.loc[~testable, "test"].str.startswith("not testable").all()


@pytest.mark.parametrize("name", sorted(SETS))
def test_numbers_finite_on_every_set(name):
    _check_numbers(_table(name))


def test_paper_verdicts():
    df = _table("paper")
    got = {(r.id, r.formulation): r.verdict for r in df.itertuples()}
    assert got == PAPER_VERDICTS


def test_compute_is_fast_and_pure():
    t0 = time.perf_counter()
    a = claims.compute(P, SETTINGS)
    assert time.perf_counter() - t0 < 3.0
    pd.testing.assert_frame_equal(a, _table("paper"))


def test_main_writes_csv(tmp_path):
    out = tmp_path / "tables" / "claims.csv"
    claims.main(CONFIG, str(out))
    back = pd.read_csv(out)
    assert list(back.columns) == claims.COLUMNS
    assert len(back) == len(_table("paper"))
    blank = back["measured"].isna()
    assert (back.loc[blank, "verdict"] == NT).all()


# ---------------------------------------------------------------------------- numbers behind the verdicts
def test_unified_poles_are_real_so_underdamping_claims_fail():
    lam = np.linalg.eigvals(_paper_A(P))
    assert np.all(np.abs(lam.imag) < 1e-9 * np.maximum(np.abs(lam), 1))     # no complex pair at all
    np.testing.assert_allclose(np.sort(lam.real), [-81.8535, -8.1532, -0.0050, 0.0], atol=5e-4)
    df = _table("paper")
    assert _row(df, "8.1-a")["measured"] == pytest.approx(1.0)              # min damping ratio
    assert _row(df, "6.2-b")["measured"] < claims.VISIBLE_OVERSHOOT_PCT
    assert _row(df, "6.4.2-c")["measured"] == 0.0                          # no oscillation in ia


def test_stability_numbers():
    lam = np.linalg.eigvals(_paper_A(P))
    dynamic = lam[np.abs(lam) > 1e-12]
    assert np.sum(np.abs(lam) <= 1e-12) == 1
    assert _row(_table("paper"), "6.3-a")["measured"] == pytest.approx(dynamic.real.max(), rel=1e-9)
    assert dynamic.real.max() == pytest.approx(-1 / (P.battery.Rth * P.battery.Cth), rel=1e-3)


def _paper_B(p: model.Parameters) -> np.ndarray:
    """The paper's Fig. 3 input matrix (inputs Voc, T_load): the oracle of tests/conftest.py."""
    return fig3_matrices(p, "paper")[1]


def _t63_wm_after_voc_step(A: np.ndarray, B: np.ndarray) -> float:
    """63 % rise time of wm after a Voc step, by bisection on expm (independent of studies.claims)."""
    import scipy.linalg
    keep = [0, 1, 2]                                    # SOC feeds nothing back
    Ak, bk = A[np.ix_(keep, keep)], B[keep, 0]
    x_inf = -np.linalg.solve(Ak, bk)                     # response to a unit Voc step from 0
    wm = lambda t: (x_inf - scipy.linalg.expm(Ak * t) @ x_inf)[2] / x_inf[2]
    lo, hi = 0.0, 1.0
    while wm(hi) < 1 - np.exp(-1):
        lo, hi = hi, 2 * hi
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if wm(mid) < 1 - np.exp(-1) else (lo, mid)
    return hi


def test_bandwidth_numbers_and_formulation_artefact():
    df = _table("paper")
    b = P.battery
    lam = np.sort(np.abs(np.linalg.eigvals(_paper_A(P))))
    w_em = lam[2]                                                           # 8.1532 rad/s
    paper, thev, both = (_row(df, "6.3-b", f) for f in ("paper", "thevenin", "both"))
    # each formulation's bandwidth is the speed at which wm follows Voc in that model
    t63 = _t63_wm_after_voc_step(_paper_A(P), _paper_B(P))
    assert t63 == pytest.approx(b.Rth * b.Cth, rel=0.01)                    # the RC lag: ~200 s
    bw_paper = model.bandwidth(model.unified(P, "paper"), "Voc", "wm")
    assert paper["measured"] == pytest.approx(bw_paper * t63, rel=1e-6)
    assert paper["verdict"] == thev["verdict"] == R
    # but the paper's bandwidth is 1/(Rth Cth), the Thevenin one the electromechanical mode: the "both" row
    assert bw_paper == pytest.approx(1 / (b.Rth * b.Cth), rel=0.01)
    bw_thev = model.bandwidth(model.unified(P, "thevenin"), "Voc", "wm")
    assert bw_thev / w_em == pytest.approx(1.0, abs=0.05)
    assert both["measured"] == pytest.approx(bw_paper / bw_thev, rel=1e-9) and both["measured"] < 1e-3
    assert both["verdict"] == PARTLY and "artefact" in both["evidence"]
    for f in ("paper", "thevenin"):     # the formulations' poles are identical
        np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(model.unified_matrices(P, f)[0])),
                                   np.sort_complex(np.linalg.eigvals(_paper_A(P))), atol=1e-9)


def test_eigenstructure_attribution_numbers():
    d, b = P.drivetrain, P.battery
    dt = np.linalg.eigvals([[-d.Ra / d.La, -d.Kv / d.La], [d.Kt / d.Jeq, -d.Beq / d.Jeq]])
    dt_rs = np.linalg.eigvals([[-(d.Ra + b.Rs) / d.La, -d.Kv / d.La], [d.Kt / d.Jeq, -d.Beq / d.Jeq]])
    uni = np.sort(np.linalg.eigvals(_paper_A(P)).real)[:2]
    assert np.all(dt.imag != 0) and np.all(dt_rs.imag == 0)                 # Rs alone makes the pair real
    rc_shift = np.max(np.abs(np.sort(uni) - np.sort(dt_rs.real)) / np.abs(np.sort(dt_rs.real)))
    df = _table("paper")
    assert _row(df, "6.4.1-b")["measured"] == pytest.approx(rc_shift, rel=1e-6)
    assert rc_shift < claims.WEAK_INTERACTION_SHIFT
    assert _row(df, "6.4.1-a")["measured"] == pytest.approx(abs(uni.min() - dt[0]) / abs(dt[0]), rel=1e-6)


def test_time_scale_numbers():
    wn = np.sort(np.abs(np.linalg.eigvals(_paper_A(P))))[::-1]
    df = _table("paper")
    assert _row(df, "6.4.2-a")["measured"] == pytest.approx(min(wn[0] / wn[1], wn[1] / wn[2]), rel=1e-9)
    assert _row(df, "6.4.2-b")["measured"] == pytest.approx(wn[1] / wn[2], rel=1e-9)


def test_margin_numbers():
    d = P.drivetrain
    dt = np.linalg.eigvals([[-d.Ra / d.La, -d.Kv / d.La], [d.Kt / d.Jeq, -d.Beq / d.Jeq]])
    slow = np.sort(np.abs(np.linalg.eigvals(_paper_A(P)).real))[2]        # 8.1532
    assert _row(_table("paper"), "6.4.5-a")["measured"] == pytest.approx(-dt.real.max() / slow, rel=1e-9)


def test_cth_sweep_numbers():
    re = []
    for c in sorted(CONFIG["studies"]["pole_migration"]["Cth_F"]):
        lam = np.linalg.eigvals(_paper_A(P.replace(Cth=c)))
        lam = lam[np.abs(lam) > 1e-12]
        re.append(lam.real[np.argmin(np.abs(lam))])                           # the slow RC pole
        assert re[-1] == pytest.approx(-1 / (P.battery.Rth * c), rel=0.01)
    assert np.all(np.diff(re) > 0)
    assert _row(_table("paper"), "6.4.3-a")["measured"] == 1.0
    # the sweep is sorted before judging "increasing Cth": a reversed config gives the same row
    settings = {**SETTINGS, "pole_migration": {**SETTINGS["pole_migration"],
                                               "Cth_F": SETTINGS["pole_migration"]["Cth_F"][::-1]}}
    assert _row(claims.compute(P, settings), "6.4.3-a")["verdict"] == R


def test_regen_mirror_and_energy_numbers():
    s, r = common.step_settings(CONFIG, "step_load"), common.step_settings(CONFIG, "regen")
    base = common.step_simulation(P, "paper", {**s, "T_load_step_Nm": s["T_load_before_Nm"]})
    mot, reg = common.step_simulation(P, "paper", s), common.step_simulation(P, "paper", r)
    k = (r["T_load_step_Nm"] - r["T_load_before_Nm"]) / (s["T_load_step_Nm"] - s["T_load_before_Nm"])
    for name in ("ia", "wm", "Vc"):
        d_m, d_r = mot[name] - base[name], reg[name] - base[name]
        assert np.max(np.abs(d_r - k * d_m)) <= 1e-8 * np.max(np.abs(d_m))
    df = _table("paper")
    assert _row(df, "6.4.4-b")["measured"] < 1e-8
    # battery terminal energy by the trapezoid rule on Vterm * ia (independent of model.energy)
    e = {n: np.trapezoid(x["Vterm"] * x["ia"], x.t) for n, x in (("b", base), ("m", mot), ("r", reg))}
    dE_m, dE_r = e["m"] - e["b"], e["r"] - e["b"]
    asym = abs(dE_m - dE_r / k) / max(abs(dE_m), abs(dE_r / k))
    assert _row(df, "6.4.4-c")["measured"] == pytest.approx(asym, rel=1e-3)
    assert abs(dE_r) > abs(dE_m)            # more comes back at the terminals: the sag is quadratic


def test_capacitor_voltage_lags_the_current():
    # Vc (paper) = Voc - Rth/(1 + s Rth Cth) ia exactly: a first-order lag of the current, so it cannot
    # drop "immediately" while Rth Cth (200 s) >> the current's rise (~0.3 s)
    s = common.step_settings(CONFIG)
    sim = common.step_simulation(P, "paper", s)
    t, vc, ia = sim.t, sim["Vc"], sim["ia"]
    k0 = np.searchsorted(t, s["t_step_s"])
    rise = ia[-1] - ia[k0]
    k90 = k0 + np.argmax(np.abs(ia[k0:] - ia[k0]) >= 0.9 * abs(rise))
    eventual = -P.battery.Rth * (ia[-1] - ia[k0])                           # Vc change at the new equilibrium
    share = (vc[k90] - vc[k0]) / eventual
    assert _row(_table("paper"), "6.2-c", "paper")["measured"] == pytest.approx(share, rel=0.01)
    assert share < 0.01


def test_drivetrain_only_step_uses_step_metrics():
    # the drivetrain-only load step is measured by model.transient.step_metrics (no Vc/SOC/Vterm there)
    s = common.step_settings(CONFIG)
    sim = Context(P, SETTINGS).drivetrain_step()
    m = model.transient.step_metrics(sim, s["t_step_s"])
    assert "vc_change_V" not in m and "vterm_sag_V" not in m
    d = P.drivetrain
    A = np.array([[-d.Ra / d.La, -d.Kv / d.La], [d.Kt / d.Jeq, -d.Beq / d.Jeq]])
    x_end = np.linalg.solve(A, -np.array([P.battery.Voc / d.La, -s["T_load_step_Nm"] / d.Jeq]))
    assert m["final_current_A"] == pytest.approx(x_end[0], rel=1e-6)
    m_uni = model.transient.step_metrics(common.step_simulation(P, "paper", s), s["t_step_s"])
    ratio = abs(m_uni["peak_current_A"]) / abs(m["peak_current_A"])
    assert _row(_table("paper"), "6.4.5-b")["measured"] == pytest.approx(ratio, rel=1e-12)
    assert not hasattr(claims, "_ia_metrics")


def _pair_zeta(p: model.Parameters) -> float:
    """Damping ratio of the two fastest poles of the paper's A (the drivetrain pair at these parameters)."""
    lam = np.linalg.eigvals(_paper_A(p))
    l1, l2 = lam[np.argsort(-np.abs(lam))[:2]]
    return float(-(l1 + l2).real / (2 * np.sqrt((l1 * l2).real)))


def test_pair_damping_numbers():
    sweep = CONFIG["studies"]["pole_migration"]
    z_rs = [_pair_zeta(P.replace(Rs=v)) for v in sorted(sweep["Rs_Ohm"])]
    z_rth = [_pair_zeta(P.replace(Rth=v)) for v in sorted(sweep["Rth_Ohm"])]
    np.testing.assert_allclose([z_rs[0], z_rs[2], z_rs[-1]], [0.968, 1.742, 7.15], atol=5e-3)
    assert np.all(np.diff(z_rs) > 0)                     # more Rs, more damping
    assert abs(z_rth[-1] - z_rth[0]) / z_rth[0] < 1e-5   # Rth: flat (the RC pair is a short at 8 rad/s)
    df = _table("paper")
    assert _row(df, "6.4.3-d")["measured"] == pytest.approx(-(z_rs[-1] - z_rs[0]) / z_rs[0], rel=1e-6)
    assert _row(df, "6.4.3-c")["measured"] == pytest.approx(-(z_rth[-1] - z_rth[0]) / z_rth[0], rel=1e-3, abs=1e-9)
    assert _row(df, "6.4.3-c")["verdict"] == _row(df, "6.4.3-d")["verdict"] == X
    # the pair damping is what model.modes.drivetrain_damping_ratio gives
    assert drivetrain_damping_ratio(model.unified(P)) == pytest.approx(z_rs[2], rel=1e-9)


def test_sag_numbers_do_not_depend_on_the_horizon():
    s = common.step_settings(CONFIG)
    dT = s["T_load_step_Nm"] - s["T_load_before_Nm"]
    sags = []
    for rth in sorted(CONFIG["studies"]["pole_migration"]["Rth_Ohm"]):
        q = P.replace(Rth=rth)
        A, B = _paper_A(q), _paper_B(q)
        eq = lambda T: np.linalg.solve(A[:3, :3], -(B[:3] @ [q.battery.Voc, T]))
        x0, x1 = eq(s["T_load_before_Nm"]), eq(s["T_load_step_Nm"])
        vt = lambda x: x[0] - q.battery.Rs * x[1]
        sags.append(vt(x0) - vt(x1))
        assert sags[-1] == pytest.approx((q.battery.Rs + rth) * (x1[1] - x0[1]), rel=1e-9)
    np.testing.assert_allclose([sags[0], sags[-1]], [2.25, 10.0], rtol=0.01)
    long = {**CONFIG, "studies": {**SETTINGS, "step_load": {**s, "horizon_s": 3.0}}}
    for cfg in (CONFIG, long):                   # the full config is accepted too (backward compatible)
        row = _row(claims.compute(P, cfg), "6.4.3-b")
        assert row["measured"] == pytest.approx((sags[-1] - sags[0]) / sags[0], rel=1e-9)
        assert row["verdict"] == PARTLY           # sag amplified, damping not reduced


def test_speed_settles_to_the_equilibrium_in_two_stages():
    s = common.step_settings(CONFIG)
    A, B = _paper_A(P), _paper_B(P)
    x1 = np.linalg.solve(A[:3, :3], -(B[:3] @ [P.battery.Voc, s["T_load_step_Nm"]]))
    sim = common.step_simulation(P, "paper", s)
    k0 = np.searchsorted(sim.t, s["t_step_s"])
    assert x1[2] == pytest.approx(394.1, abs=0.05)
    row = _row(_table("paper"), "6.2-e")
    assert row["measured"] == pytest.approx(sim["wm"][k0] - x1[2], rel=1e-9)
    assert row["verdict"] == R
    # the modal split: after the drivetrain modes have died out, wm - wm_eq is the slow mode alone
    lam_rc = -1 / (P.battery.Rth * P.battery.Cth)
    total, slow = modal_split(model.unified(P), sim.x[k0], np.array([P.battery.Voc, s["T_load_step_Nm"]]),
                                np.array([0, 0, 1.0, 0]), complex(lam_rc))
    assert total == pytest.approx(x1[2] - sim["wm"][k0], rel=1e-9)
    t_end = sim.t[-1] - s["t_step_s"]
    slow_pole = np.max(np.linalg.eigvals(A)[np.abs(np.linalg.eigvals(A)) > 1e-12].real)
    assert sim["wm"][-1] - x1[2] == pytest.approx(-slow * np.exp(slow_pole * t_end), rel=1e-6)
    assert 0.15 < slow / total < 0.2                     # ~18 % of the drop comes on the 200 s time scale


def test_mirror_metric_is_the_regen_study_one():
    s, r = common.step_settings(CONFIG, "step_load"), common.step_settings(CONFIG, "regen")
    base = common.step_simulation(P, "paper", {**s, "T_load_step_Nm": s["T_load_before_Nm"]})
    mot, reg = common.step_simulation(P, "paper", s), common.step_simulation(P, "paper", r)
    dev = regen.mirror_deviation(mot, reg, s["t_step_s"], baseline=base)
    assert _row(_table("paper"), "6.4.4-b")["measured"] >= dev
    assert _row(_table("paper"), "6.4.4-b")["measured"] < 1e-8


# ---------------------------------------------------------------------------- flips
@pytest.mark.parametrize("name,cid,formulation,expected", FLIPS, ids=[f"{c}-{f}-{n}" for n, c, f, _ in FLIPS])
def test_verdict_flips(name, cid, formulation, expected):
    before = PAPER_VERDICTS[(cid, formulation)]
    assert expected != before, "a flip test must expect a different verdict"
    row = _row(_table(name), cid, formulation)
    assert row["verdict"] == expected, row["evidence"]
    assert np.isfinite(row["measured"]) and np.isfinite(row["threshold"])


def test_every_parameter_dependent_claim_has_a_flip():
    flipped = {(c, f) for _, c, f, _ in FLIPS}
    fixed = {("6.3-a", "both"),      # no valid set is unstable (passive circuit): verdict logic tested below
             ("6.2-e", "both"),      # likewise: a passive drivetrain always settles to a lower speed
             ("6.4.3-a", "both"),    # holds for every parameter set: d lambda/d Cth = -lambda p_Vc / Cth
             ("6.4.4-b", "both")}    # superposition: no parameter of a linear model can flip it
    testable = {k for k, v in PAPER_VERDICTS.items() if v != NT}
    assert testable - flipped - fixed == set()


def _unstable_plant() -> ct.StateSpace:
    """The paper's Fig. 3 model written out with a negative friction Beq = -12 N m s/rad, so that
    Ra B + Kt Kv < 0 and a real pole sits in the right half-plane.  No valid parameter set does this
    (``Parameters`` requires Beq >= 0: the circuit is passive), so the system is built here, not
    through ``Parameters``."""
    A, B = fig3_matrices(dataclasses.replace(P, drivetrain=dataclasses.replace(P.drivetrain, Beq=-12.0)), "paper")
    return ct.ss(A, B, np.eye(4), np.zeros((4, 2)), states=list(model.STATES), inputs=list(model.INPUTS),
                 outputs=list(model.STATES), name="unstable")


def test_stability_and_settling_verdicts_on_an_unstable_plant():
    # 6.3-a and 6.2-e cannot flip on a valid parameter set; their verdict logic is tested directly on the
    # numbers of an unstable plant (and of the paper's), measured the way the section modules measure them
    s = common.step_settings(CONFIG)
    dT = s["T_load_step_Nm"] - s["T_load_before_Nm"]
    for sys, stable in ((_unstable_plant(), False), (model.unified(P), True)):
        m = model.modes(sys)
        dyn, origin = m[m["natural_freq_rad_s"] > ORIGIN_TOL], m[m["natural_freq_rad_s"] <= ORIGIN_TOL]
        max_re = float(dyn["real"].max())
        assert (max_re < 0) == stable
        assert len(origin) == 1 and origin["mode"].iloc[0] == "energy (SOC)"
        verdict = section_6_3.stability_verdict(max_re, len(origin), origin["mode"].iloc[0])
        assert verdict == (R if stable else X)
        # 6.2-e: the load step makes dwm/dt fall at once (-dT/Jeq, read from B); the stable plant settles
        # to a lower speed, the unstable one never settles (its equilibrium is even above): only partly
        slope = b_entry(sys, "wm", "T_load") * dT
        assert slope == pytest.approx(-dT / P.drivetrain.Jeq, rel=1e-15) and slope < 0
        x0, _ = model.equilibrium(sys, np.array([P.battery.Voc, s["T_load_before_Nm"]]), {"SOC": 0.8})
        x1, _ = model.equilibrium(sys, np.array([P.battery.Voc, s["T_load_step_Nm"]]), {"SOC": 0.8})
        drop = x0[2] - x1[2]
        assert (drop > 0) == stable
        assert section_6_2.settling_verdict(slope, max_re, drop) == (R if stable else PARTLY)
    # the rest of the two verdict tables
    assert section_6_3.stability_verdict(-0.005, 2, None) == X                 # two integrators
    assert section_6_3.stability_verdict(-0.005, 1, "electrochemical") == X    # the origin pole is not SOC
    assert section_6_3.stability_verdict(0.0, 1, "energy (SOC)") == X          # a marginal dynamic mode
    assert section_6_2.settling_verdict(0.0, -1.0, 1.0) == X                   # no drop
    assert section_6_2.settling_verdict(-1.0, -1.0, -1.0) == PARTLY            # settles, but higher


def test_sections_on_an_unstable_plant_keep_the_table_contract():
    # Sections 6.2 and 6.3 sweep nothing, so they can run on the (unvalidated) negative-friction set of
    # the previous test: the rows that need a decaying response turn "not testable" instead of reporting
    # an undefined number, and the rows keep the contract (no inf, blanks only for "not testable")
    q = dataclasses.replace(P, drivetrain=dataclasses.replace(P.drivetrain, Beq=-12.0))
    assert_equal_to_rounding(model.unified_matrices(q)[0], _unstable_plant().A)
    c = Context(q, SETTINGS)
    rows = section_6_2.claims(c) + section_6_3.claims(c)
    df = pd.DataFrame([r.row() for r in rows], columns=claims.COLUMNS)
    _check_numbers(df)
    assert _row(df, "6.3-a")["verdict"] == X and _row(df, "6.3-a")["measured"] > 0
    assert _row(df, "6.2-e")["verdict"] == PARTLY and "does not settle" in _row(df, "6.2-e")["evidence"]
    assert set(df.loc[df["id"] == "6.3-b", "verdict"]) == {NT}


@pytest.mark.parametrize("name", ["underdamped", "fast_rc", "lossy"])
def test_mirror_symmetry_holds_for_any_parameters(name):
    row = _row(_table(name), "6.4.4-b")
    assert row["verdict"] == X and row["measured"] < 1e-8


def test_formulation_rows():
    df = _table("paper")
    # compared like with like (the internal node voltage), the capacitor-voltage rows agree
    for cid in ("6.2-c", "6.2-d", "6.4.4-a"):
        a, b = _row(df, cid, "paper"), _row(df, cid, "thevenin")
        assert a["verdict"] == b["verdict"], cid
        assert a["measured"] == pytest.approx(b["measured"], rel=1e-6, abs=1e-12), cid
        assert "node voltage" in a["test"] and "node voltage" in b["test"]
    # while the state Vc moves the other way in the Thevenin formulation (reported, not judged)
    assert "other way" in _row(df, "6.2-c", "thevenin")["evidence"]
    # the bandwidth: each formulation consistent with itself, the two far apart (the artefact)
    assert _row(df, "6.3-b", "both")["verdict"] == PARTLY
    # with a fast RC pair the paper's bandwidth artefact disappears: the formulations agree
    fast = _table("fast_rc")
    assert _row(fast, "6.3-b", "both")["verdict"] == R
    assert _row(fast, "6.2-c", "paper")["verdict"] == _row(fast, "6.2-c", "thevenin")["verdict"] == R


# ---------------------------------------------------------------------------- layout and records
def test_settings_or_full_config_give_the_same_table():
    pd.testing.assert_frame_equal(claims.compute(P, CONFIG), _table("paper"))


def test_package_layout():
    # one module per paper section, each under ~400 lines, each row in its module's section
    pkg = ROOT / "studies" / "claims"
    assert not (ROOT / "studies" / "claims.py").exists()
    for f in pkg.glob("*.py"):
        assert len(f.read_text().splitlines()) <= 400, f.name
    c = Context(P, SETTINGS)
    ids = []
    for section in claims.SECTIONS:
        rows = section.claims(c)
        assert rows and all(isinstance(r, Claim) and r.section == section.SECTION for r in rows), section.__name__
        ids += [r.id for r in rows]
    assert ids == list(_table("paper")["id"])                   # the sections, in the table's order


def test_claim_record_enforces_the_contract():
    ok = dict(id="6.2-a", section="6.2", claim="words", test="a test", measured=1.0, threshold=0.9,
              verdict=R, formulation="both", evidence="numbers")
    row = Claim(**ok).row()
    assert list(row) == claims.COLUMNS and row["measured"] == 1.0
    assert math.copysign(1.0, Claim(**{**ok, "measured": -0.0}).row()["measured"]) == 1.0   # no "-0.0" in the CSV
    with pytest.raises(dataclasses.FrozenInstanceError):
        Claim(**ok).verdict = X
    nt = Claim(**{**ok, "measured": None, "threshold": None, "verdict": NT}).row()
    assert math.isnan(nt["measured"]) and math.isnan(nt["threshold"])
    for bad in ({"measured": math.inf}, {"threshold": math.nan}, {"measured": None}, {"verdict": "maybe"},
                {"formulation": "other"}, {"section": "6.3"}, {"verdict": NT}):
        with pytest.raises(ValueError):
            Claim(**{**ok, **bad})
