"""Tests of the analysis helpers in model/: the drivetrain pair (model.analysis.modes.drivetrain_pair, the one
rule behind drivetrain_damping_ratio), the exact modal split (model.analysis.modes.modal_split), the rise
time (model.analysis.transient.rise_time) and the generic load step (model.analysis.transient.load_step_response).

Reference values are computed independently here: numpy/scipy eigen-decompositions and matrix
exponentials on matrices written out from the circuit equations, closed forms, bisection.
"""

from __future__ import annotations

import itertools
import math

import control as ct
import numpy as np
import pytest
import scipy.linalg

import model
from conftest import fig3_matrices
from model.analysis.modes import drivetrain_damping_ratio, drivetrain_pair, modal_split, pair_damping_ratio
from model.analysis.transient import RISE_SHARE, load_step_response, rise_time
from studies import common, pole_migration


def _paper_A(p: model.Parameters) -> np.ndarray:
    """The paper's Fig. 3 state matrix (states Vc, ia, wm, SOC): the oracle of tests/conftest.py."""
    return fig3_matrices(p, "paper")[0]


def _pair_by_brute_force(A: np.ndarray, states=("Vc", "ia", "wm", "SOC")) -> np.ndarray:
    """The two dynamic poles (two real ones, or a conjugate pair) with the largest ia + wm
    participation, from numpy's eigenvectors (left ones as the rows of inv(V))."""
    lam, V = np.linalg.eig(A)
    P = np.abs(V * np.linalg.inv(V).T)
    P = P / P.sum(axis=0)
    share = sum(P[states.index(s)] for s in ("ia", "wm") if s in states)
    dyn = [i for i in range(lam.size) if abs(lam[i]) > 1e-12]
    best, best_share = None, -1.0
    for i, j in itertools.combinations(dyn, 2):
        real_pair = abs(lam[i].imag) <= 1e-9 * abs(lam[i]) and abs(lam[j].imag) <= 1e-9 * abs(lam[j])
        conjugates = abs(lam[i].imag) > 1e-9 * abs(lam[i]) and abs(lam[i] - np.conj(lam[j])) < 1e-9 * abs(lam[i])
        if (real_pair or conjugates) and share[i] + share[j] > best_share:
            best, best_share = np.array([lam[i], lam[j]]), share[i] + share[j]
    return best


def _poles(df) -> np.ndarray:
    return (df["real"] + 1j * df["imag"]).to_numpy()


# ---------------------------------------------------------------------------- drivetrain pair
def test_drivetrain_pair_at_the_papers_parameters_is_the_two_fast_real_poles(paper_params):
    sys = model.unified(paper_params)
    pair = drivetrain_pair(sys)
    assert list(pair["mode"]) == ["electrical", "electromechanical"]       # agrees with the labels here
    np.testing.assert_allclose(np.sort(pair["real"]), [-81.8535, -8.1532], atol=5e-5)
    np.testing.assert_allclose(np.sort_complex(_poles(pair)), np.sort_complex(_pair_by_brute_force(_paper_A(paper_params))),
                               rtol=1e-9)
    # the index is that of model.analysis.modes' table, so the rows can be looked up there
    table = model.modes(sys)
    assert table.loc[pair.index, "real"].tolist() == pair["real"].tolist()


def test_drivetrain_pair_of_the_drivetrain_only_model_is_its_complex_pair(paper_params):
    pair = drivetrain_pair(model.drivetrain_only(paper_params))
    lam = _poles(pair)
    assert lam[0] == pytest.approx(np.conj(lam[1]), rel=1e-12) and abs(lam[0].imag) == pytest.approx(6.4679, abs=5e-5)
    d = paper_params.drivetrain
    a, b, c = d.Ra / d.La, d.Beq / d.Jeq, d.Kt * d.Kv / (d.La * d.Jeq)
    zeta = (a + b) / (2 * math.sqrt(a * b + c))                             # closed form of the 2x2 drivetrain
    assert drivetrain_damping_ratio(model.drivetrain_only(paper_params)) == pytest.approx(zeta, rel=1e-12)
    assert zeta == pytest.approx(0.968, abs=5e-4)


def test_pair_damping_ratio_of_two_real_poles_exceeds_one(paper_params):
    d, Rs = paper_params.drivetrain, paper_params.battery.Rs
    a, b, c = (d.Ra + Rs) / d.La, d.Beq / d.Jeq, d.Kt * d.Kv / (d.La * d.Jeq)
    zeta = (a + b) / (2 * math.sqrt(a * b + c))
    sys = model.drivetrain_only(paper_params, include_Rs=True)
    assert np.all(drivetrain_pair(sys)["imag"] == 0)                        # Rs alone makes the pair real
    assert drivetrain_damping_ratio(sys) == pytest.approx(zeta, rel=1e-12) and zeta > 1
    assert pair_damping_ratio(-2.0, -8.0) == pytest.approx(10 / (2 * 4))    # (s + 2)(s + 8): zeta = 1.25
    assert math.isnan(pair_damping_ratio(1.0, -1.0))                        # a pole right of the origin


@pytest.mark.parametrize("changes", [dict(Cth=0.1, Rth=0.04), dict(Rs=0.0, Rth=0.05, Cth=2.0),
                                     dict(Ra=0.005, Rs=0.0, Beq=100.0, Cth=0.1, Rth=1.0)])
def test_drivetrain_pair_where_the_rc_mode_mixes_into_it(paper_params, changes):
    # the RC mode mixes into the drivetrain pair: the labels no longer single out two drivetrain modes
    # (the label rule used to raise here); participation still picks one whole conjugate pair
    p = paper_params.replace(**changes)
    sys = model.unified(p)
    table = model.modes(sys)
    assert table["mode"].isin(["electrical", "electromechanical"]).sum() != 2
    lam = _poles(drivetrain_pair(sys))
    assert lam[0].imag != 0 and lam[0] == pytest.approx(np.conj(lam[1]), rel=1e-12)   # never half a pair
    np.testing.assert_allclose(np.sort_complex(lam), np.sort_complex(_pair_by_brute_force(_paper_A(p))), rtol=1e-9)
    zeta = drivetrain_damping_ratio(sys)
    assert zeta == pytest.approx(-lam[0].real / abs(lam[0]), rel=1e-12) and zeta < 1


def test_pole_migration_uses_the_one_rule(paper_params):
    # the pole-migration table's pair damping is drivetrain_pair's, also on a sweep where the labels mix
    p = paper_params.replace(Cth=0.1)
    df = pole_migration.compute(p, {"Cth_F": [0.1], "Rth_Ohm": [0.01, 0.04], "Rs_Ohm": [0.04]})
    for (name, value), g in df.groupby(["parameter", "value"]):
        expected = drivetrain_damping_ratio(model.unified(p.replace(**{name: value})))
        # the same rule on the same system; the table's A is built batched (model.sweep_modes), which
        # sums the interconnection differently from python-control (~1 ulp), hence rounding, not ==
        assert g["drivetrain_damping_ratio"].nunique() == 1
        np.testing.assert_allclose(g["drivetrain_damping_ratio"], expected, rtol=1e-12)
        lam = _pair_by_brute_force(_paper_A(p.replace(**{name: value})))
        assert expected == pytest.approx(pair_damping_ratio(*lam), rel=1e-9)


def test_drivetrain_pair_needs_two_dynamic_drivetrain_modes(paper_params):
    with pytest.raises(ValueError, match="no ia or wm"):
        drivetrain_pair(model.battery_only(paper_params))
    one = ct.ss([[-2.0]], [[1.0]], [[1.0]], [[0.0]], states=["ia"], inputs=["Voc"], outputs=["ia"], name="one")
    with pytest.raises(ValueError, match="at least two dynamic poles"):
        drivetrain_pair(one)


# ---------------------------------------------------------------------------- modal split
def test_modal_split_of_the_speed_drop(paper_params):
    p = paper_params
    sys = model.unified(p)
    u0, u1 = np.array([p.battery.Voc, 0.0]), np.array([p.battery.Voc, 50.0])
    x0, _ = model.equilibrium(sys, u0, {"SOC": p.initial_state.SOC})
    row = np.array([0.0, 0.0, 1.0, 0.0])
    lam_rc = -1 / (p.battery.Rth * p.battery.Cth)
    total, slow = modal_split(sys, x0, u1, row, complex(lam_rc))
    # total: the change to the equilibrium, solved here from the 3x3 block (SOC feeds nothing back)
    A = _paper_A(p)
    Bu = np.array([u1[0] / (p.battery.Rth * p.battery.Cth), 0.0, -u1[1] / p.drivetrain.Jeq])
    x_eq = np.linalg.solve(A[:3, :3], -Bu)
    assert total == pytest.approx(x_eq[2] - x0[2], rel=1e-10)
    # slow: once the drivetrain modes have died out (e^(-8.15 t)), wm - wm_eq is the RC mode alone
    lam = np.linalg.eigvals(A[:3, :3])
    slow_pole = lam[np.argmin(np.abs(lam))].real
    for t in (3.0, 10.0, 100.0):
        x_t = x_eq + scipy.linalg.expm(A[:3, :3] * t) @ (x0[:3] - x_eq)
        assert x_t[2] - x_eq[2] == pytest.approx(-slow * np.exp(slow_pole * t), rel=1e-8)
    assert 0.15 < slow / total < 0.2                       # ~18 % of the drop on the 200 s time scale


def test_modal_split_takes_both_members_of_a_complex_pair(paper_params):
    # the drivetrain-only model has one complex pair and nothing else: the pair carries all of it
    sys = model.drivetrain_only(paper_params)
    lam = np.linalg.eigvals(np.asarray(sys.A))
    total, part = modal_split(sys, np.zeros(2), np.array([paper_params.battery.Voc, 0.0]), np.array([0.0, 1.0]),
                              complex(lam[0]))
    assert part == pytest.approx(total, rel=1e-12)
    assert total == pytest.approx(model.equilibrium(sys, np.array([paper_params.battery.Voc, 0.0]))[0][1], rel=1e-12)


def test_modal_split_refuses_an_integrator_output(paper_params):
    sys = model.unified(paper_params)
    with pytest.raises(ValueError, match="integrator"):
        modal_split(sys, np.zeros(4), np.array([400.0, 0.0]), np.array([0.0, 0.0, 0.0, 1.0]), -0.005)


# ---------------------------------------------------------------------------- rise time
def test_rise_time_of_a_first_order_lag():
    tau = 0.7
    lag = ct.ss([[-1 / tau]], [[1 / tau, 0.0]], [[1.0]], [[0.0, 0.0]], states=["x"], inputs=["Voc", "T_load"],
                outputs=["x"], name="lag")
    assert rise_time(lag, [0.0, 0.0], [2.0, 0.0], "x") == pytest.approx(tau, rel=1e-8)   # 63 %: one time constant
    assert rise_time(lag, [1.0, 0.0], [0.0, 0.0], "x", share=0.9) == pytest.approx(tau * math.log(10), rel=1e-8)
    assert RISE_SHARE == pytest.approx(1 - math.exp(-1))


def _t63_by_bisection(A: np.ndarray, b: np.ndarray, j: int) -> float:
    x_inf = -np.linalg.solve(A, b)                                   # unit step from the origin
    f = lambda t: (x_inf - scipy.linalg.expm(A * t) @ x_inf)[j] / x_inf[j]
    lo, hi = 0.0, 1.0
    while f(hi) < 1 - math.exp(-1):
        lo, hi = hi, 2 * hi
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(mid) < 1 - math.exp(-1) else (lo, mid)
    return hi


def test_rise_time_of_wm_after_a_voc_step(paper_params):
    p = paper_params
    Voc, T0 = p.battery.Voc, 0.0
    A = _paper_A(p)[:3, :3]
    b_paper = np.array([1 / (p.battery.Rth * p.battery.Cth), 0.0, 0.0])        # Voc enters through dVc/dt
    t63 = rise_time(model.unified(p, "paper"), [Voc, T0], [1.01 * Voc, T0], "wm", integrators={"SOC": 0.8})
    assert t63 == pytest.approx(_t63_by_bisection(A, b_paper, 2), rel=1e-7)
    assert t63 == pytest.approx(p.battery.Rth * p.battery.Cth, rel=0.01)       # the RC lag, ~200 s
    # in the Thevenin formulation Voc reaches the terminals at once: wm follows on the drivetrain time scale
    At = model.unified_matrices(p, "thevenin")[0][:3, :3]
    t63_th = rise_time(model.unified(p, "thevenin"), [Voc, T0], [1.01 * Voc, T0], "wm")
    assert t63_th == pytest.approx(_t63_by_bisection(At, np.array([0.0, 1 / p.drivetrain.La, 0.0]), 2), rel=1e-7)
    assert t63_th < 1.0


def test_rise_time_edge_cases(paper_params):
    Voc = paper_params.battery.Voc
    sys = model.unified(paper_params, "thevenin", extended=True)
    # Vterm jumps with Voc (feedthrough) past 63 % of its change at once
    assert rise_time(sys, [Voc, 0.0], [1.01 * Voc, 0.0], "Vterm") == 0.0
    # SOC is held by the equilibrium: no change, no rise time
    assert math.isnan(rise_time(sys, [Voc, 0.0], [1.01 * Voc, 0.0], "SOC"))
    with pytest.raises(KeyError):
        rise_time(sys, [Voc, 0.0], [1.01 * Voc, 0.0], "omega")


# ---------------------------------------------------------------------------- load step
def test_load_step_response_equals_the_studies_load_step(paper_params):
    p = paper_params
    kw = dict(T_before=0.0, T_after=50.0, t_step=2.0, horizon=6.0, dt=1e-3)
    ours = load_step_response(model.unified(p, "paper", extended=True), Voc=p.battery.Voc,
                              integrators={"SOC": p.initial_state.SOC}, **kw)
    theirs = common.load_step(p, "paper", start="equilibrium", **kw)
    np.testing.assert_array_equal(ours.t, theirs.t)
    np.testing.assert_array_equal(ours.u, theirs.u)
    np.testing.assert_array_equal(ours.x, theirs.x)
    np.testing.assert_array_equal(ours.y, theirs.y)


def test_load_step_response_of_the_drivetrain_only_model(paper_params):
    p, d = paper_params, paper_params.drivetrain
    sys = model.drivetrain_only(p)
    sim = load_step_response(sys, Voc=p.battery.Voc, T_before=0.0, T_after=50.0, t_step=2.0, horizon=6.0, dt=1e-3)
    A = np.array([[-d.Ra / d.La, -d.Kv / d.La], [d.Kt / d.Jeq, -d.Beq / d.Jeq]])
    eq = lambda T: np.linalg.solve(A, -np.array([p.battery.Voc / d.La, -T / d.Jeq]))
    np.testing.assert_allclose(sim.x[0], eq(0.0), rtol=1e-12)                  # starts at the pre-step equilibrium
    k = np.searchsorted(sim.t, 2.0)
    assert sim.t[k] == 2.0 and sim["T_load"][k - 1] == 0.0 and sim["T_load"][k] == 50.0
    np.testing.assert_allclose(sim.x[-1], eq(50.0), rtol=1e-6)                # settled 4 s after the step
    x_end = eq(50.0) + scipy.linalg.expm(A * 4.0) @ (eq(0.0) - eq(50.0))      # exact solution at the end
    np.testing.assert_allclose(sim.x[-1], x_end, rtol=1e-10)
    start = load_step_response(sys, Voc=p.battery.Voc, T_before=0.0, T_after=50.0, t_step=2.0, horizon=6.0, dt=1e-3,
                               x0=np.zeros(2))
    np.testing.assert_array_equal(start.x[0], [0.0, 0.0])
    with pytest.raises(ValueError, match="inputs"):
        load_step_response(model.battery_only(p), Voc=400.0, T_before=0.0, T_after=1.0, t_step=1.0, horizon=2.0,
                           dt=0.1)
