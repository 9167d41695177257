"""Tests of studies.claims (the package: one module per paper section, studies/claims/shared.py for
the thresholds, the Claim record and the context): the table's contract, the verdicts at the
paper's parameters with the numbers behind them recomputed independently (numpy on the paper's
Fig. 3 matrices, scipy), the flip of every parameter-dependent verdict on a parameter set that
makes the opposite true, and the paper-vs-Thevenin rows that must differ.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
from pathlib import Path

import control as ct
import numpy as np
import pandas as pd
import pytest

import model
from conftest import assert_equal_to_rounding, fig3_matrices
from model.analysis.modes import ORIGIN_TOL, drivetrain_damping_ratio, modal_split
from studies import claims, common, regen
from studies.claims import section_6_2, section_6_3, section_6_4_3
from studies.claims.shared import Claim, Context, b_entry

ROOT = Path(__file__).resolve().parents[1]
CONFIG = common.load_config(ROOT / "config" / "paper.yaml")
SETTINGS = CONFIG["studies"]
P = common.parameters(CONFIG)

REQUIRED_IDS = {
    "6.2-a", "6.2-b", "6.2-c", "6.2-d", "6.2-e", "6.2-f", "6.3-a", "6.3-b", "6.4.1-a", "6.4.1-b",
    "6.4.2-a", "6.4.2-b", "6.4.2-c", "6.4.3-a", "6.4.3-b", "6.4.3-b2", "6.4.3-c", "6.4.3-d", "6.4.3-e",
    "6.4.4-a", "6.4.4-b", "6.4.4-c", "6.4.5-a", "6.4.5-a2", "6.4.5-b", "8.1-a",
    "6.4.5-d",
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
    ("6.4.3-a", "both"): R, ("6.4.3-b", "both"): PARTLY, ("6.4.3-b2", "both"): X, ("6.4.3-c", "both"): X,
    ("6.4.3-d", "both"): X, ("6.4.3-e", "both"): X,
    ("6.4.4-a", "paper"): R, ("6.4.4-a", "thevenin"): R, ("6.4.4-b", "both"): X,
    ("6.4.4-c", "both"): PARTLY,
    ("6.4.5-a", "both"): X, ("6.4.5-a2", "both"): PARTLY, ("6.4.5-b", "both"): X, ("6.4.5-c", "both"): NT,
    ("8.1-a", "both"): X,
    ("6.4.5-d", "both"): X,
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
    # ten times the armature inductance: the unified model's drivetrain pair is complex (zeta 0.55), so the
    # Thevenin Voc -> wm channel resonates (0.73 dB) and wm overshoots 12.6 % after a Voc step, while the old
    # "bandwidth x t63 within [0.5, 2]" test still passed (1.92)
    "la_resonant": dict(La=0.01),
    # a large, fast RC pair (Rth = 1.75 Ohm, Rth Cth = 8.75 ms: its corner near the current loop's crossover):
    # every closed-loop margin of the drivetrain-only PI is smaller on the unified model (6.4.5-d)
    "fast_large_rc": dict(Rs=0.014, Rth=1.75, Cth=0.005),
    # Rth = 1 Ohm, Rth Cth = 2 ms: the unified loop gets a finite gain margin, and with the measured duty rule
    # smaller phase and vector margins, but larger delay margins (6.4.5-d partly)
    "fast_rc_1ohm": dict(Rth=1.0, Cth=0.002),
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
    ("la_resonant", "6.3-b", "thevenin", X),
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
    ("rc_near_drivetrain", "6.4.3-b2", "both", R),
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
    ("fast_rc", "6.4.5-a", "both", PARTLY),
    ("underdamped", "6.4.5-a2", "both", X),
    ("lc_ringing", "6.4.5-b", "both", PARTLY),
    ("underdamped", "8.1-a", "both", R),
    ("la_resonant", "8.1-a", "both", R),
    ("rc_near_drivetrain", "8.1-a", "both", PARTLY),
    ("fast_large_rc", "6.4.5-d", "both", R),
    ("fast_rc_1ohm", "6.4.5-d", "both", PARTLY),
]


def _params(name: str) -> model.Parameters:
    return P if name == "paper" else P.replace(**SETS[name])


@functools.lru_cache(maxsize=None)
def _table(name: str) -> pd.DataFrame:
    """The claims table of one parameter set, computed once for the whole file (``claims.compute`` is
    pure, checked by test_compute_is_pure): every test reads its rows from here."""
    return claims.compute(_params(name), SETTINGS)


@functools.lru_cache(maxsize=None)
def _section_6_4_3(variant: str) -> pd.DataFrame:
    """Only the Section 6.4.3 rows (the sweeps) at the paper's parameters under changed study settings,
    computed once per variant: "reversed" (the Cth sweep in descending order), "short" (a 3 s horizon)
    and "long" (a 2000 s horizon, past the RC time constants)."""
    s = common.step_settings(CONFIG)
    settings = {
        "reversed": {**SETTINGS, "pole_migration": {**SETTINGS["pole_migration"],
                                                    "Cth_F": SETTINGS["pole_migration"]["Cth_F"][::-1]}},
        "short": {**SETTINGS, "step_load": {**s, "horizon_s": 3.0}},
        "long": {**SETTINGS, "step_load": {**s, "horizon_s": 2000.0, "dt_s": 0.5}},
    }[variant]
    rows = section_6_4_3.claims(Context(P, settings))
    return pd.DataFrame([r.row() for r in rows], columns=claims.COLUMNS)


@functools.lru_cache(maxsize=None)
def _sim(which: str) -> model.Simulation:
    """The paper-formulation load step at the paper's parameters, simulated once for the file: "motoring"
    (step_load), "regen" or "baseline" (no step), by studies.common.step_simulation."""
    s, r = common.step_settings(CONFIG, "step_load"), common.step_settings(CONFIG, "regen")
    settings = {"motoring": s, "regen": r, "baseline": {**s, "T_load_step_Nm": s["T_load_before_Nm"]}}[which]
    return common.step_simulation(P, "paper", settings)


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


@functools.lru_cache(maxsize=None)
def _recomputed_paper_table() -> tuple[pd.DataFrame, dict[str, list[Claim]]]:
    """A second ``claims.compute`` at the paper's parameters, from the full config (accepted too, backward
    compatible), with each section module's ``claims`` wrapped to record what it returned: the one extra
    computation that the purity and layout tests share."""
    per_section, originals = {}, {m: m.claims for m in claims.SECTIONS}

    def recorder(module):
        def wrapped(c):
            per_section[module.__name__] = rows = originals[module](c)
            return rows
        return wrapped

    try:
        for m in claims.SECTIONS:
            m.claims = recorder(m)
        df = claims.compute(P, CONFIG)
    finally:
        for m, f in originals.items():
            m.claims = f
    return df, per_section


def test_compute_is_pure():
    # a second computation gives the cached table exactly and leaves its inputs untouched (no timing here:
    # benchmarks/claims.py times it)
    config_before = copy.deepcopy(CONFIG)
    df, _ = _recomputed_paper_table()
    pd.testing.assert_frame_equal(df, _table("paper"))
    assert CONFIG == config_before
    assert P == common.parameters(CONFIG)


def test_main_writes_csv(tmp_path, monkeypatch):
    # main() builds the parameters from the config, hands compute() the studies section and writes what it
    # returns; compute() itself is tested above, so the cached table stands in for it here
    seen = []

    def fake_compute(p, settings):
        seen.append((p, settings))
        return _table("paper")

    monkeypatch.setattr(claims, "compute", fake_compute)
    out = tmp_path / "tables" / "claims.csv"
    claims.main(CONFIG, str(out))
    assert seen == [(P, SETTINGS)]
    back = pd.read_csv(out)
    assert list(back.columns) == claims.COLUMNS
    assert len(back) == len(_table("paper"))
    blank = back["measured"].isna()
    assert (back.loc[blank, "verdict"] == NT).all()
    assert list(back["id"]) == list(_table("paper")["id"])
    np.testing.assert_allclose(back["measured"], _table("paper")["measured"], rtol=1e-12)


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
    assert paper["measured"] == pytest.approx(abs(bw_paper * t63 - 1), rel=1e-3)      # the prediction error
    assert paper["measured"] < 1e-3 and thev["measured"] < claims.RESPONSE_TIME_TOL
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


def test_bandwidth_test_fails_on_a_resonant_channel():
    # La = 0.01 H: the unified model's drivetrain pair is complex (zeta 0.55).  In the Thevenin formulation the
    # Voc -> wm channel then has a resonant peak and wm overshoots after a Voc step: one number (the
    # bandwidth) does not describe that response.  The old test, bandwidth x t63 within [0.5, 2], passed here.
    import scipy.linalg
    q = _params("la_resonant")
    A, B = fig3_matrices(q, "thevenin")
    Ak, bk = A[:3, :3], B[:3, 0]                                   # SOC feeds nothing back
    lam = np.linalg.eigvals(Ak)
    assert np.sum(np.abs(lam.imag) > 1e-9) == 2                    # a complex pair
    w = np.logspace(-2, 3, 20001)
    g0 = abs(np.linalg.solve(-Ak, bk)[2])
    mag = np.abs(np.linalg.solve(1j * w[:, None, None] * np.eye(3) - Ak, np.broadcast_to(bk, (w.size, 3))[..., None])
                 [:, 2, 0])                                           # |G(jw)| of Voc -> wm, one solve per frequency
    peak_db = 20 * np.log10(mag.max() / g0)
    assert peak_db > claims.FIRST_ORDER_PEAK_DB                    # 0.73 dB
    bw = w[np.argmax(mag < g0 / np.sqrt(2))]
    x_inf = -np.linalg.solve(Ak, bk)
    t = np.linspace(0.0, 5.0, 5001)
    E = scipy.linalg.expm(Ak * (t[1] - t[0]))                      # exact step of the free response
    dev = np.empty((t.size, 3))
    dev[0] = x_inf
    for k in range(1, t.size):
        dev[k] = E @ dev[k - 1]
    wm = (x_inf[2] - dev[:, 2]) / x_inf[2]
    overshoot = 100 * (wm.max() - 1)
    assert overshoot > claims.FIRST_ORDER_OVERSHOOT_PCT             # 12.6 %
    t63 = t[np.argmax(wm >= 1 - np.exp(-1))]
    assert 0.5 <= bw * t63 <= 2.0                                   # the old band: "reproduced"
    row = _row(_table("la_resonant"), "6.3-b", "thevenin")
    assert row["verdict"] == X
    assert row["measured"] == pytest.approx(abs(bw * t63 - 1), abs=0.01)
    assert "resonant peak" in row["evidence"] and "overshoots" in row["evidence"]
    assert "complex pair" in row["evidence"]
    # the paper's formulation at La = 0.01: its Voc -> wm channel is the RC low-pass, still first-order-like
    assert _row(_table("la_resonant"), "6.3-b", "paper")["verdict"] == R


def test_bandwidth_verdict_needs_every_part():
    tol, peak, over = claims.RESPONSE_TIME_TOL, claims.FIRST_ORDER_PEAK_DB, claims.FIRST_ORDER_OVERSHOOT_PCT
    assert section_6_3.bandwidth_verdict(0.0, 0.0, 0.0) == R
    assert section_6_3.bandwidth_verdict(tol, peak, over) == R
    assert section_6_3.bandwidth_verdict(0.0, 0.0, 2 * over) == X          # time predicted, but an overshoot
    assert section_6_3.bandwidth_verdict(0.0, 2 * peak, 0.0) == X          # a resonant peak
    assert section_6_3.bandwidth_verdict(1.5 * tol, 0.0, 0.0) == X         # first-order-like, mispredicted
    # the analysis behind it, on a first-order lag a/(s + a) and on a second-order pair of damping 0.3
    from studies.claims.shared import resonant_peak_db, step_overshoot_pct
    lag = ct.ss([[-2.0]], [[2.0]], [[1.0]], [[0.0]], states=["x"], inputs=["u"], outputs=["y"])
    assert resonant_peak_db(lag, "u", "y")[0] <= 1e-12
    assert step_overshoot_pct(lag, [0.0], [1.0], "y") == 0.0
    z, wn = 0.3, 5.0
    pair = ct.ss([[0.0, 1.0], [-wn ** 2, -2 * z * wn]], [[0.0], [wn ** 2]], [[1.0, 0.0]], [[0.0]],
                 states=["x", "v"], inputs=["u"], outputs=["y"])
    assert resonant_peak_db(pair, "u", "y")[0] == pytest.approx(-20 * np.log10(2 * z * np.sqrt(1 - z ** 2)), rel=1e-6)
    assert step_overshoot_pct(pair, [0.0], [1.0], "y") == pytest.approx(
        100 * np.exp(-np.pi * z / np.sqrt(1 - z ** 2)), rel=1e-4)


def test_evidence_follows_the_computed_poles():
    # 8.1-a and 6.4.3-c state which pairs are complex from the computed poles: at the paper's parameters the
    # only complex pair is the drivetrain-only one and the unified pair is real; at La = 0.01 the unified
    # model has its own complex pair, and the text says so
    paper, res = _table("paper"), _table("la_resonant")
    e = _row(paper, "8.1-a")["evidence"]
    assert "the only complex pair" in e and "the drivetrain-only model has the complex pair" in e
    assert "the unified model has" not in e
    e = _row(res, "8.1-a")["evidence"]
    assert "the only complex pair" not in e and "the unified model has the complex pair" in e
    lam = np.linalg.eigvals(_paper_A(_params("la_resonant")))
    assert np.sum(np.abs(lam.imag) > 1e-9) == 2
    assert "the pair is real at every Rth" in _row(paper, "6.4.3-c")["evidence"]
    e = _row(res, "6.4.3-c")["evidence"]
    assert "the pair is complex at every Rth" in e and "once the pair is real" not in e
    assert "real at every" not in e


def test_impedance_and_damping_rows_say_what_the_numbers_show():
    # "more battery impedance, more damping" holds for Rs only; over Rth the pair's damping is flat
    # (the rows say so from the computed trends) -- and where Rth does lower the damping, they say that
    d = _row(_table("paper"), "6.4.3-d")["evidence"]
    assert "more damping through Rs and no change in damping through Rth" in d
    for cid in ("6.4.3-b", "6.4.3-b2", "6.4.3-c"):
        assert "no change in damping through Rth" in _row(_table("paper"), cid)["evidence"], cid
    d = _row(_table("lc_ringing"), "6.4.3-d")["evidence"]
    assert "more damping through Rs and less damping through Rth" in d
    assert "less damping through Rth" in _row(_table("lc_ringing"), "6.4.3-c")["evidence"]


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


def _drivetrain_A(p: model.Parameters, include_Rs: bool) -> np.ndarray:
    d = p.drivetrain
    R = d.Ra + (p.battery.Rs if include_Rs else 0.0)
    return np.array([[-R / d.La, -d.Kv / d.La], [d.Kt / d.Jeq, -d.Beq / d.Jeq]])


def test_margin_numbers():
    # 6.4.5-a isolates the RC pair (drivetrain with Rs vs unified): no effect at the paper's parameters;
    # 6.4.5-a2 gives Rs's own effect (ideal source vs drivetrain with Rs): the old ~3x decay ratio
    dt, dt_rs = (np.linalg.eigvals(_drivetrain_A(P, rs)) for rs in (False, True))
    uni = np.sort(np.linalg.eigvals(_paper_A(P)).real)[:2]               # -81.85, -8.1532
    zeta = lambda l1, l2: float(-(l1 + l2).real / (2 * np.sqrt((l1 * l2).real)))
    df = _table("paper")
    rc, rs = _row(df, "6.4.5-a"), _row(df, "6.4.5-a2")
    assert rc["measured"] == pytest.approx(dt_rs.real.max() / uni.max(), rel=1e-9)
    assert rc["measured"] == pytest.approx(0.9998, abs=1e-4)
    assert zeta(*dt_rs) / zeta(*uni) == pytest.approx(1.0001, abs=1e-4)
    assert rc["verdict"] == X and "the same" in rc["evidence"]
    assert rs["measured"] == pytest.approx(dt.real.max() / dt_rs.real.max(), rel=1e-9)
    assert rs["measured"] == pytest.approx(3.067, abs=1e-3)
    assert zeta(*dt) / zeta(*dt_rs) == pytest.approx(0.5557, abs=1e-4)
    assert rs["verdict"] == PARTLY
    assert "optimistic" in rs["evidence"] and "pessimistic" in rs["evidence"]


def test_rs_alone_never_makes_both_margins_optimistic():
    # why 6.4.5-a2 has no "reproduced" flip: in the two-state drivetrain R enters only a = R/La.  With
    # a > b (= Beq/Jeq) a larger R slows the slow real pole but raises zeta; with b > a it speeds the
    # slowest decay.  A random search over drivetrains confirms that ignoring Rs is never optimistic on both
    rng = np.random.default_rng(0)
    zeta = lambda l1, l2: float(-(l1 + l2).real / (2 * np.sqrt((l1 * l2).real)))
    for _ in range(2000):
        q = P.replace(Ra=10 ** rng.uniform(-3, 0), La=10 ** rng.uniform(-4, -1), Beq=10 ** rng.uniform(-3, 2),
                      Jeq=10 ** rng.uniform(-1, 2), Rs=10 ** rng.uniform(-3, 0))
        dt, dt_rs = (np.linalg.eigvals(_drivetrain_A(q, rs)) for rs in (False, True))
        decay_opt = -dt.real.max() / -dt_rs.real.max() >= 1 + claims.MARGIN_REL
        zeta_opt = zeta(*dt) >= zeta(*dt_rs) * (1 + claims.MARGIN_REL)
        assert not (decay_opt and zeta_opt), q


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
    assert _row(_section_6_4_3("reversed"), "6.4.3-a")["verdict"] == R


def test_regen_mirror_and_energy_numbers():
    s, r = common.step_settings(CONFIG, "step_load"), common.step_settings(CONFIG, "regen")
    base, mot, reg = _sim("baseline"), _sim("motoring"), _sim("regen")
    k = (r["T_load_step_Nm"] - r["T_load_before_Nm"]) / (s["T_load_step_Nm"] - s["T_load_before_Nm"])
    for name in ("ia", "wm", "Vc"):
        d_m, d_r = mot[name] - base[name], reg[name] - base[name]
        assert np.max(np.abs(d_r - k * d_m)) <= 1e-8 * np.max(np.abs(d_m))
    df = _table("paper")
    assert _row(df, "6.4.4-b")["measured"] < 1e-8
    # battery terminal energy by the trapezoid rule on Vterm * ia (independent of model.analysis.energy)
    e = {n: np.trapezoid(x["Vterm"] * x["ia"], x.t) for n, x in (("b", base), ("m", mot), ("r", reg))}
    dE_m, dE_r = e["m"] - e["b"], e["r"] - e["b"]
    asym = abs(dE_m - dE_r / k) / max(abs(dE_m), abs(dE_r / k))
    assert _row(df, "6.4.4-c")["measured"] == pytest.approx(asym, rel=1e-3)
    assert abs(dE_r) > abs(dE_m)            # more comes back at the terminals: the sag is quadratic


def test_capacitor_voltage_lags_the_current():
    # Vc (paper) = Voc - Rth/(1 + s Rth Cth) ia exactly: a first-order lag of the current, so it cannot
    # drop "immediately" while Rth Cth (200 s) >> the current's rise (~0.3 s)
    s = common.step_settings(CONFIG)
    sim = _sim("motoring")
    t, vc, ia = sim.t, sim["Vc"], sim["ia"]
    k0 = np.searchsorted(t, s["t_step_s"])
    rise = ia[-1] - ia[k0]
    k90 = k0 + np.argmax(np.abs(ia[k0:] - ia[k0]) >= 0.9 * abs(rise))
    eventual = -P.battery.Rth * (ia[-1] - ia[k0])                           # Vc change at the new equilibrium
    share = (vc[k90] - vc[k0]) / eventual
    assert _row(_table("paper"), "6.2-c", "paper")["measured"] == pytest.approx(share, rel=0.01)
    assert share < 0.01


def test_drivetrain_only_step_uses_step_metrics():
    # the drivetrain-only load step is measured by model.analysis.transient.step_metrics (no Vc/SOC/Vterm there)
    s = common.step_settings(CONFIG)
    sim = Context(P, SETTINGS).drivetrain_step()
    m = model.analysis.transient.step_metrics(sim, s["t_step_s"])
    assert "vc_change_V" not in m and "vterm_sag_V" not in m
    d = P.drivetrain
    A = np.array([[-d.Ra / d.La, -d.Kv / d.La], [d.Kt / d.Jeq, -d.Beq / d.Jeq]])
    x_end = np.linalg.solve(A, -np.array([P.battery.Voc / d.La, -s["T_load_step_Nm"] / d.Jeq]))
    assert m["final_current_A"] == pytest.approx(x_end[0], rel=1e-6)
    m_uni = model.analysis.transient.step_metrics(_sim("motoring"), s["t_step_s"])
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
    # the pair damping is what model.analysis.modes.drivetrain_damping_ratio gives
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
    for df in (_table("paper"), _section_6_4_3("short"), _section_6_4_3("long")):
        row = _row(df, "6.4.3-b")
        assert row["measured"] == pytest.approx((sags[-1] - sags[0]) / sags[0], rel=1e-9)
        assert row["verdict"] == PARTLY           # sag amplified, damping not reduced
        assert "quasi-static horizon" in row["test"]


def _sag_on_the_horizon(q: model.Parameters, after: float) -> float:
    """Terminal-voltage sag ``after`` seconds after the configured load step, from the equilibrium, by expm
    on the Fig. 3 matrices (independent of model.core.simulate): Vterm = Vc - Rs ia."""
    import scipy.linalg
    s = common.step_settings(CONFIG)
    A, B = _paper_A(q), _paper_B(q)
    Ak, Bk = A[:3, :3], B[:3]
    x0 = np.linalg.solve(Ak, -(Bk @ [q.battery.Voc, s["T_load_before_Nm"]]))
    x1 = np.linalg.solve(Ak, -(Bk @ [q.battery.Voc, s["T_load_step_Nm"]]))
    x = x1 + scipy.linalg.expm(Ak * after) @ (x0 - x1)
    vt = lambda x: x[0] - q.battery.Rs * x[1]
    return float(vt(x0) - vt(x))


def test_sag_on_the_transient_horizon_does_not_grow_with_rth():
    # 6.4.3-b2 judges the configured horizon: 4 s after the step the sag is 2.0165-2.0172 V across a 32x
    # range of Rth (the capacitor has barely charged: Rth Cth = 50-1600 s), so the sag part fails there
    s = common.step_settings(CONFIG)
    after = s["horizon_s"] - s["t_step_s"]
    rths = sorted(CONFIG["studies"]["pole_migration"]["Rth_Ohm"])
    sags = [_sag_on_the_horizon(P.replace(Rth=r), after) for r in rths]
    assert 2.016 < min(sags) and max(sags) < 2.0175
    row = _row(_table("paper"), "6.4.3-b2")
    assert row["measured"] == pytest.approx((sags[-1] - sags[0]) / sags[0], rel=1e-3)
    assert row["measured"] < claims.SAG_AMPLIFIED and row["verdict"] == X
    assert f"{after:g} s after the step" in row["test"] and "transient horizon" in row["test"]
    assert "all exceed the horizon" in row["evidence"]
    # on a horizon past the RC time constants the same row sees the growth (the sag part holds: partly)
    long = _row(_section_6_4_3("long"), "6.4.3-b2")
    long_sags = [_sag_on_the_horizon(P.replace(Rth=r), 2000.0 - s["t_step_s"]) for r in rths]
    assert long["measured"] == pytest.approx((long_sags[-1] - long_sags[0]) / long_sags[0], rel=1e-3)
    assert long["measured"] > claims.SAG_AMPLIFIED and long["verdict"] == PARTLY
    assert "all exceed the horizon" not in long["evidence"]


def test_speed_settles_to_the_equilibrium_in_two_stages():
    s = common.step_settings(CONFIG)
    A, B = _paper_A(P), _paper_B(P)
    x1 = np.linalg.solve(A[:3, :3], -(B[:3] @ [P.battery.Voc, s["T_load_step_Nm"]]))
    sim = _sim("motoring")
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
    base, mot, reg = _sim("baseline"), _sim("motoring"), _sim("regen")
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
def test_package_layout():
    # one module per paper section, each under ~400 lines, each row in its module's section
    pkg = ROOT / "studies" / "claims"
    assert not (ROOT / "studies" / "claims.py").exists()
    for f in pkg.glob("*.py"):
        assert len(f.read_text().splitlines()) <= 400, f.name
    _, per_section = _recomputed_paper_table()                 # what each section module returned
    ids = []
    for section in claims.SECTIONS:
        rows = per_section[section.__name__]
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


# ---------------------------------------------------------------------------- 6.4.5-d (closed loop)
@pytest.mark.parametrize("name", ["paper", "fast_large_rc", "fast_rc_1ohm"])
def test_closed_loop_margin_row_counts_the_optimistic_margins(name):
    # 6.4.5-d recomputed from model.control: per duty rule, each margin of the drivetrain-only evaluation
    # against the unified one; measured = the share of (rule, margin) pairs where it is larger by 1 %
    from model import control as mc
    from studies.claims.shared import CONTROL_MARGINS, MARGIN_REL

    row = _row(_table(name), "6.4.5-d")
    m = mc.margin_comparison(_params(name), SETTINGS.get("control"))
    flags = []
    for rule in mc.DUTY_RULES:
        assert m[("stable", rule, "drivetrain_only")] and m[("stable", rule, "unified")]
        for k in CONTROL_MARGINS:
            a, b = (abs(m[(rule, plant)][k]) for plant in mc.PLANTS)
            flags.append(not math.isinf(b) if math.isinf(a) else a >= (1 + MARGIN_REL) * b)
    assert row["measured"] == pytest.approx(np.mean(flags), abs=1e-15)
    assert row["threshold"] == 1.0
    assert f"{sum(flags)} of {len(flags)} optimistic" in row["evidence"]
    if name == "paper":
        # the battery's series resistance and sag lower the loop gain: the unified loop crosses over lower,
        # with more phase and delay margin, so ignoring the battery is pessimistic, not optimistic
        for rule in mc.DUTY_RULES:
            dt, uni = m[(rule, "drivetrain_only")], m[(rule, "unified")]
            assert uni["phase_margin_deg"] > dt["phase_margin_deg"] and uni["delay_margin_s"] > dt["delay_margin_s"]
            assert math.isinf(dt["gain_margin_db"]) and math.isinf(uni["gain_margin_db"])


def test_closed_loop_margin_row_splits_the_change_between_rs_and_the_rc_pair():
    # 6.4.5-d's evidence: at the paper's parameters the whole margin change comes from Rs; removing only the RC
    # pair (unified -> drivetrain with Rs) moves the phase margin by < 1 % of what removing Rs does, and every
    # margin by less than the audit's 1 %; the fast, large RC set is the other way round
    from model import control as mc
    from studies.claims.shared import MARGIN_REL

    for name in ("paper", "fast_large_rc"):
        m = mc.margin_comparison(_params(name), SETTINGS.get("control"), plants=mc.ELEMENT_PLANTS)
        ev = _row(_table(name), "6.4.5-d")["evidence"]
        for rule in mc.DUTY_RULES:
            uni, rs, dt = (m[(rule, p)] for p in ("unified", "drivetrain_with_Rs", "drivetrain_only"))
            d_rc = rs["phase_margin_deg"] - uni["phase_margin_deg"]
            d_rs = dt["phase_margin_deg"] - rs["phase_margin_deg"]
            assert f"phase margin {d_rc:+.3g} deg" in ev and f"{d_rs:+.3g} deg" in ev
            if name == "paper":
                assert abs(d_rc) < 0.01 * abs(d_rs) and d_rs < 0
                for k in ("phase_margin_deg", "delay_margin_s"):
                    assert abs(rs[k] - uni[k]) < MARGIN_REL * uni[k] and dt[k] <= (1 - MARGIN_REL) * rs[k]
            else:
                assert abs(d_rc) > 10 * abs(d_rs)
        if name == "paper":
            assert ("the series resistance Rs makes the simpler model's margins pessimistic" in ev
                    and "the RC pair (Rth||Cth, the electrochemical dynamics) does not move the margins" in ev)
        else:
            assert "gain-reduction margin 0.2065 (-13.7 dB)" in ev and "+13.7 dB" not in ev
            assert "the RC pair (Rth||Cth, the electrochemical dynamics) makes the simpler model's margins optimistic" in ev
