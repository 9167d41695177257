"""Tests of model.core.simulate and model.analysis.transient: ZOH exactness, agreement with an independent stiff
integrator fed the paper's equations, equilibria solved by hand, SOC bookkeeping, linearity, the
paper-vs-Thevenin formulation contract, and step metrics on known cases.
"""

from __future__ import annotations

import types

import control as ct
import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
import scipy.optimize

import model
from model.analysis import transient
from conftest import stiff_pulse

VOC = 400.0


def _eqs(p, formulation):
    """Right-hand side written from the paper's equations (Sections 4.3.1/4.3.2, 5.3), not from A, B."""
    b, d = p.battery, p.drivetrain

    def paper(t, x, Voc, T):
        Vc, ia, wm, _ = x
        return [((Voc - Vc) / b.Rth - ia) / b.Cth,            # Cth dVc/dt = (Voc - Vc)/Rth - ia
                (Vc - b.Rs * ia - d.Ra * ia - d.Kv * wm) / d.La,  # La dia/dt = Vterm - Ra ia - Kv wm
                (d.Kt * ia - d.Beq * wm - T) / d.Jeq,          # Jeq dwm/dt = Kt ia - Beq wm - T
                -ia / b.Qnom]                                  # dSOC/dt = -ia/Qnom

    def thevenin(t, x, Voc, T):
        Vc, ia, wm, _ = x
        return [(ia - Vc / b.Rth) / b.Cth,                     # RC pair: Cth dVc/dt = ia - Vc/Rth
                (Voc - Vc - b.Rs * ia - d.Ra * ia - d.Kv * wm) / d.La,
                (d.Kt * ia - d.Beq * wm - T) / d.Jeq,
                -ia / b.Qnom]

    return paper if formulation == "paper" else thevenin


def _hand_equilibrium(p, T, Voc=VOC):
    """DC: the capacitor carries no current, the inductor no voltage; R_total = Ra + Rs + Rth."""
    b, d = p.battery, p.drivetrain
    Rt = d.Ra + b.Rs + b.Rth
    wm = (d.Kt * Voc - Rt * T) / (d.Kt * d.Kv + Rt * d.Beq)
    ia = (d.Beq * wm + T) / d.Kt
    return ia, wm


def _load_step(p, formulation, T_after=50.0, t_step=0.5, horizon=2.0, dt=1e-3, extended=False, x0=None):
    sys = model.unified(p, formulation, extended=extended)
    t = model.time_grid(horizon, dt, [t_step])
    u = model.step_inputs(t, VOC, 0.0, T_after, t_step)
    if x0 is None:
        x0 = model.initial_state_vector(p, formulation)
    return model.simulate(sys, t, u, x0)


# ----------------------------------------------------------------------- ZOH exactness
def test_first_order_step_is_the_closed_form():
    a, b = 3.0, 2.0
    sys = ct.ss([[-a]], [[b]], [[1.0]], [[0.0]])
    t = np.linspace(0.0, 2.0, 401)
    x0, u0 = 0.7, 1.5
    sim = model.simulate(sys, t, np.full((t.size, 1), u0), np.array([x0]))
    exact = x0 * np.exp(-a * t) + b * u0 / a * (1 - np.exp(-a * t))
    np.testing.assert_allclose(sim.x[:, 0], exact, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(sim.y[:, 0], exact, rtol=1e-13, atol=1e-15)


def test_first_order_piecewise_constant_input_on_a_non_uniform_grid():
    rng = np.random.default_rng(0)
    a, b = 5.0, -1.5
    sys = ct.ss([[-a]], [[b]], [[1.0]], [[0.0]])
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.001, 0.3, 60))])
    u = rng.normal(size=(t.size, 1))
    sim = model.simulate(sys, t, u, np.array([2.0]))
    x = [2.0]
    for k, h in enumerate(np.diff(t)):  # exact solution of dx/dt = -a x + b u_k over [t_k, t_k+1]
        x.append(np.exp(-a * h) * x[-1] + b / a * (1 - np.exp(-a * h)) * u[k, 0])
    np.testing.assert_allclose(sim.x[:, 0], x, rtol=1e-12, atol=1e-14)


def test_pure_integrator_sums_the_held_input_exactly():
    sys = ct.ss([[0.0]], [[1.0]], [[1.0]], [[0.0]])
    t = np.array([0.0, 0.1, 0.35, 0.4, 1.0, 2.5])
    u = np.array([[1.0], [-2.0], [4.0], [0.5], [3.0], [99.0]])  # the last sample is never held
    sim = model.simulate(sys, t, u, np.array([1.0]))
    np.testing.assert_allclose(sim.x[:, 0], 1.0 + np.concatenate([[0], np.cumsum(u[:-1, 0] * np.diff(t))]),
                               rtol=1e-14)


def test_non_uniform_grid_with_breakpoint_equals_uniform_fine_grid(paper_params):
    sys = model.unified(paper_params, "paper")
    t_step = 0.7505
    fine = model.time_grid(2.0, 1e-4, [t_step])
    coarse = model.time_grid(2.0, 1e-2, [t_step])
    assert t_step in coarse and t_step in fine
    assert len(np.unique(np.round(np.diff(coarse), 12))) > 1  # really non-uniform
    x0 = model.initial_state_vector(paper_params, "paper")
    a = model.simulate(sys, fine, model.step_inputs(fine, VOC, 0.0, 50.0, t_step), x0)
    b = model.simulate(sys, coarse, model.step_inputs(coarse, VOC, 0.0, 50.0, t_step), x0)
    idx = np.searchsorted(fine, coarse)
    np.testing.assert_allclose(fine[idx], coarse, rtol=0, atol=1e-12)
    for j in range(4):
        dev_a = a.x[idx, j] - x0[j]
        dev_b = b.x[:, j] - x0[j]
        np.testing.assert_allclose(dev_b, dev_a, rtol=0, atol=1e-9 * np.abs(dev_a).max())


# ----------------------------------------------------------- independent integrator
@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
def test_agrees_with_radau_on_the_papers_equations(paper_params, formulation):
    """Startup from the paper's initial state (T_load = 0), then a 50 N m load step at 0.5 s."""
    t_step, horizon = 0.5, 1.5
    sim = _load_step(paper_params, formulation, t_step=t_step, horizon=horizon, dt=1e-3)
    rhs = _eqs(paper_params, formulation)
    atol = [1e-9, 1e-9, 1e-9, 1e-15]
    x0 = model.initial_state_vector(paper_params, formulation)
    before, after = sim.t <= t_step, sim.t >= t_step
    r1 = scipy.integrate.solve_ivp(rhs, (0.0, t_step), x0, method="Radau", t_eval=sim.t[before],
                                   rtol=1e-10, atol=atol, args=(VOC, 0.0))
    r2 = scipy.integrate.solve_ivp(rhs, (t_step, horizon), r1.y[:, -1], method="Radau", t_eval=sim.t[after],
                                   rtol=1e-10, atol=atol, args=(VOC, 50.0))
    assert r1.success and r2.success
    ref = np.hstack([r1.y, r2.y[:, 1:]]).T
    assert ref.shape == sim.x.shape
    for j, name in enumerate(model.STATES):
        dev_ref, dev = ref[:, j] - x0[j], sim.x[:, j] - x0[j]  # SOC and the paper's Vc sit on big offsets
        scale = np.abs(dev_ref).max()
        assert scale > 0
        np.testing.assert_allclose(dev, dev_ref, rtol=0, atol=1e-6 * scale, err_msg=name)


# ----------------------------------------------------------------------- equilibrium
@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
@pytest.mark.parametrize("T", [0.0, 50.0, -50.0])
def test_equilibrium_matches_the_hand_dc_solution(paper_params, formulation, T):
    p = paper_params
    ia, wm = _hand_equilibrium(p, T)
    x, drift = model.equilibrium(model.unified(p, formulation), np.array([VOC, T]), {"SOC": 0.8})
    vc = VOC - p.battery.Rth * ia if formulation == "paper" else p.battery.Rth * ia
    np.testing.assert_allclose(x, [vc, ia, wm, 0.8], rtol=1e-12)
    assert set(drift) == {"SOC"}
    assert drift["SOC"] == pytest.approx(-ia / p.battery.Qnom, rel=1e-12)


@pytest.mark.parametrize("scaled", [False, True])
def test_equilibrium_solves_the_unknowns_it_is_given(paper_params, scaled, monkeypatch):
    # the one solver with its callers' keywords (model.control.equilibrium's: unknowns, a start, scaling, a
    # rest tolerance): on the nonlinear battery + drivetrain, every state but SOC from a start 20 % off gives
    # the hand DC solution; holding wm (unknowns Vc, ia) gives the armature's and the RC pair's balance at that wm
    p, T = paper_params, 50.0
    ia, wm = _hand_equilibrium(p, T)
    b, d = p.battery, p.drivetrain
    sys = model.compose([model.core.subsystems.nonlinear_battery(p, "thevenin"), model.drivetrain(p)],
                        model.core.statespace.UNIFIED_CONNECTIONS, dict(model.core.statespace.UNIFIED_INPUTS),
                        dict(model.core.statespace.UNIFIED_OUTPUTS), states=model.STATES)
    u = np.array([VOC, T])
    start = np.array([1.2 * b.Rth * ia, 0.8 * ia, 1.2 * wm, 0.7])
    x, drift = model.equilibrium(sys, u, unknowns=["Vc", "ia", "wm"], x_guess=start, scaled=scaled, xtol=1e-14,
                                 rest_tol=1e-10)
    np.testing.assert_allclose(x, [b.Rth * ia, ia, wm, 0.7], rtol=1e-10)
    assert drift["SOC"] == pytest.approx(-ia / b.Qnom, rel=1e-10) and set(drift) == {"SOC"}
    w = 0.9 * wm                                     # held: Va = Voc - (Rs + Rth) ia = Ra ia + Kv w
    x, drift = model.equilibrium(sys, u, unknowns=["Vc", "ia"], x_guess=np.r_[0.0, 0.0, w, 0.7], scaled=scaled)
    i_w = (VOC - d.Kv * w) / (d.Ra + b.Rs + b.Rth)
    np.testing.assert_allclose(x, [b.Rth * i_w, i_w, w, 0.7], rtol=1e-10)
    assert drift["wm"] == pytest.approx((d.Kt * i_w - d.Beq * w - T) / d.Jeq, rel=1e-10)
    # Newton failing: the start is returned when it is at rest to rest_tol, refused when it is not
    monkeypatch.setattr(scipy.optimize, "root", lambda fun, z0, **kw: types.SimpleNamespace(
        success=False, x=z0, message="did not converge"))
    x_eq = np.array([b.Rth * ia, ia, wm, 0.7])
    x, _ = model.equilibrium(sys, u, unknowns=["Vc", "ia", "wm"], x_guess=x_eq, scaled=scaled, rest_tol=1e-10)
    np.testing.assert_array_equal(x, x_eq)
    with pytest.raises(ValueError, match=r"no equilibrium of .* at the test point: the states still move .*"
                                         r"after Newton \(did not converge\)"):
        model.equilibrium(sys, u, unknowns=["Vc", "ia", "wm"], x_guess=start, scaled=scaled, rest_tol=1e-10,
                          at="at the test point")


def test_equilibrium_with_kt_not_kv_and_no_friction(paper_params):
    p = paper_params.replace(Kt=1.2, Kv=0.8, Beq=0.0)
    ia, wm = _hand_equilibrium(p, 30.0)
    assert ia == pytest.approx(30.0 / 1.2)  # Beq = 0: the whole torque is the load's
    x, _ = model.equilibrium(model.unified(p, "thevenin"), np.array([VOC, 30.0]))
    np.testing.assert_allclose(x[1:3], [ia, wm], rtol=1e-12)
    assert x[3] == 0.0  # integrator default
    xd, drift = model.equilibrium(model.drivetrain_only(p), np.array([VOC, 30.0]))
    assert drift == {}
    np.testing.assert_allclose(xd, [30.0 / 1.2, (VOC - p.drivetrain.Ra * 25.0) / 0.8], rtol=1e-12)


def test_long_run_settles_on_the_equilibrium(paper_params):
    """15 RC time constants (3000 s) after a startup into a 50 N m load: the slow mode is gone."""
    p = paper_params
    sys = model.unified(p, "paper")
    t = np.concatenate([np.arange(0, 10000) * 1e-3, 10.0 + np.arange(0, 2991) * 1.0])
    sim = model.simulate(sys, t, model.step_inputs(t, VOC, 50.0, 50.0, 0.0), model.initial_state_vector(p))
    ia, wm = _hand_equilibrium(p, 50.0)
    assert sim["wm"][-1] == pytest.approx(wm, rel=1e-6)
    assert sim["ia"][-1] == pytest.approx(ia, rel=1e-6)
    assert sim["Vc"][-1] == pytest.approx(VOC - p.battery.Rth * ia, rel=1e-9)
    # by then SOC falls at the equilibrium rate
    rate = (sim["SOC"][-1] - sim["SOC"][-2]) / (t[-1] - t[-2])
    assert rate == pytest.approx(-ia / p.battery.Qnom, rel=1e-6)


# ----------------------------------------------------------------- SOC and linearity
@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
def test_soc_is_the_integral_of_the_current(paper_params, formulation):
    sim = _load_step(paper_params, formulation, t_step=1.0, horizon=3.0, dt=1e-4)
    soc_change = sim["SOC"] - sim["SOC"][0]
    q = scipy.integrate.simpson(sim["ia"], x=sim.t)
    assert soc_change[-1] == pytest.approx(-q / paper_params.battery.Qnom, rel=1e-8)
    cum = scipy.integrate.cumulative_trapezoid(sim["ia"], sim.t, initial=0.0)
    np.testing.assert_allclose(soc_change, -cum / paper_params.battery.Qnom, rtol=0,
                               atol=1e-6 * abs(soc_change[-1]))
    assert soc_change[-1] < 0  # discharging


@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
def test_load_step_response_is_mirror_symmetric(paper_params, formulation):
    """Linear model: +dT and -dT deviations from the unloaded trajectory are exact mirrors."""
    sys = model.unified(paper_params, formulation, extended=True)
    x0, _ = model.equilibrium(sys, np.array([VOC, 0.0]), {"SOC": 1.0})
    t = model.time_grid(2.0, 1e-3, [0.5])
    run = lambda dT: model.simulate(sys, t, model.step_inputs(t, VOC, 0.0, dT, 0.5), x0)
    base, up, down = run(0.0), run(50.0), run(-50.0)
    d_up, d_down = up.y - base.y, down.y - base.y
    for j, name in enumerate(sys.output_labels):
        scale = np.abs(d_up[:, j]).max()
        assert scale > 0, name
        np.testing.assert_allclose(d_down[:, j], -d_up[:, j], rtol=0, atol=1e-9 * scale, err_msg=name)
    # and superposition of the two inputs
    both = model.simulate(sys, t, np.column_stack([np.where(t < 0.5, VOC, VOC + 10.0),
                                                   np.where(t < 1.0, 0.0, 50.0)]), x0)
    v_only = model.simulate(sys, t, np.column_stack([np.where(t < 0.5, VOC, VOC + 10.0), np.zeros(t.size)]), x0)
    t_only = model.simulate(sys, t, np.column_stack([np.full(t.size, VOC), np.where(t < 1.0, 0.0, 50.0)]), x0)
    d_both, d_sum = both.y - base.y, (v_only.y - base.y) + (t_only.y - base.y)
    for j, name in enumerate(sys.output_labels):
        np.testing.assert_allclose(d_both[:, j], d_sum[:, j], rtol=0, atol=1e-9 * np.abs(d_both[:, j]).max(),
                                   err_msg=name)


# ------------------------------------------------------- paper vs Thevenin formulation
def test_formulations_agree_for_constant_voc(paper_params):
    sims = {f: _load_step(paper_params, f, horizon=3.0, dt=1e-3, extended=True) for f in model.FORMULATIONS}
    p_, t_ = sims["paper"], sims["thevenin"]
    for name in ("ia", "wm", "SOC", "Vterm", "Te"):
        np.testing.assert_allclose(t_[name], p_[name], rtol=1e-9, atol=1e-9 * np.abs(p_[name]).max(), err_msg=name)
    np.testing.assert_allclose(t_["Vc"], VOC - p_["Vc"], rtol=0, atol=1e-9 * VOC)


def test_formulations_differ_for_a_voc_step(paper_params):
    """The paper's Voc enters through the RC low-pass (tau = Rth Cth = 200 s); Thevenin's at once."""
    t_step, dV = 1.0, 10.0
    t = model.time_grid(3.0, 1e-3, [t_step])
    u = np.column_stack([np.where(t < t_step, VOC, VOC + dV), np.full(t.size, 50.0)])
    dw = {}
    for f in model.FORMULATIONS:
        sys = model.unified(paper_params, f, extended=True)
        x0, _ = model.equilibrium(sys, np.array([VOC, 50.0]), {"SOC": 1.0})
        sim = model.simulate(sys, t, u, x0)
        k = np.searchsorted(t, t_step)
        dw[f] = sim["wm"] - sim["wm"][k]
        if f == "thevenin":
            # the terminal voltage jumps with Voc (direct feedthrough), the RC voltage cannot
            assert sim["Vterm"][k] - sim["Vterm"][k - 1] == pytest.approx(dV, rel=1e-12)
        else:
            assert abs(sim["Vterm"][k] - sim["Vterm"][k - 1]) < 1e-9
    g = model.dc_gain(model.unified(paper_params, "thevenin"), "Voc", "wm")
    assert g == pytest.approx(model.dc_gain(model.unified(paper_params, "paper"), "Voc", "wm"), rel=1e-12)
    # 2 s after the step: Thevenin has settled to within a few percent of the DC change, the paper
    # has moved about 1 % of it
    assert dw["thevenin"][-1] > 0.95 * g * dV
    assert 0 < dw["paper"][-1] < 0.01 * dw["thevenin"][-1]
    # exactly: paper = a/(s + a) * Thevenin, so the paper's speed deviation is the Thevenin one
    # through a first-order low-pass, dy/dt = a (x - y); exact recursion for piecewise-linear x
    a = 1 / (paper_params.battery.Rth * paper_params.battery.Cth)
    x = dw["thevenin"] * (t >= t_step)
    y = np.zeros_like(x)
    for k, h in enumerate(np.diff(t)):
        e = np.exp(-a * h)
        y[k + 1] = e * y[k] + x[k] * (1 - e) + (x[k + 1] - x[k]) * (1 - (1 - e) / (a * h))
    paper_dev = dw["paper"] * (t >= t_step)
    np.testing.assert_allclose(paper_dev, y, rtol=0, atol=1e-6 * np.abs(y).max())


# ------------------------------------------------------------------- grid and inputs
def test_time_grid_puts_breakpoints_on_the_grid():
    t = model.time_grid(6.0, 1e-3, [2.0, 2.00037, 7.0, -1.0])
    assert t[0] == 0.0 and t[-1] == 6.0
    assert 2.0 in t and 2.00037 in t
    assert np.all(np.diff(t) > 0)
    assert t.size == 6001 + 1
    t2 = model.time_grid(1.0, 0.3)
    np.testing.assert_allclose(t2, [0, 0.3, 0.6, 0.9, 1.0])


def test_time_grid_never_passes_the_horizon():
    for horizon, dt in [(1.0, 0.6), (1.0, 0.7), (10.0, 3.0), (2.0, 0.75)]:
        t = model.time_grid(horizon, dt)
        assert t[-1] == horizon, (horizon, dt, t)


@pytest.mark.parametrize("horizon,dt", [(0.0, 0.1), (-1.0, 0.1), (np.inf, 0.1), (np.nan, 0.1),
                                        (1.0, 0.0), (1.0, -0.1), (1.0, 2.0), (1.0, np.nan)])
def test_time_grid_rejects_bad_arguments(horizon, dt):
    with pytest.raises(ValueError):
        model.time_grid(horizon, dt)


def test_step_inputs_switch_at_the_step_sample():
    t = model.time_grid(1.0, 0.25, [0.6])
    u = model.step_inputs(t, VOC, 1.0, 7.0, 0.6)
    np.testing.assert_array_equal(u[:, 0], VOC)
    np.testing.assert_array_equal(u[:, 1], np.where(t < 0.6, 1.0, 7.0))
    assert u[list(t).index(0.6), 1] == 7.0  # held from the step time on


def _bad(paper_params):
    sys = model.unified(paper_params)
    t = np.linspace(0, 1, 11)
    u = np.tile([VOC, 0.0], (11, 1))
    x0 = model.initial_state_vector(paper_params)
    return sys, t, u, x0


@pytest.mark.parametrize("case", [
    "t_decreasing", "t_repeated", "t_2d", "t_single", "t_nan", "u_rows", "u_cols", "u_nan",
    "x0_len", "x0_2d", "x0_inf"])
def test_simulate_rejects_bad_arguments(paper_params, case):
    sys, t, u, x0 = _bad(paper_params)
    if case == "t_decreasing":
        t = t[::-1]
    elif case == "t_repeated":
        t = t.copy(); t[5] = t[4]
    elif case == "t_2d":
        t = t[:, None]
    elif case == "t_single":
        t, u = t[:1], u[:1]
    elif case == "t_nan":
        t = t.copy(); t[-1] = np.nan
    elif case == "u_rows":
        u = u[:-1]
    elif case == "u_cols":
        u = u[:, :1]
    elif case == "u_nan":
        u = u.copy(); u[3, 1] = np.nan
    elif case == "x0_len":
        x0 = x0[:3]
    elif case == "x0_2d":
        x0 = x0[None, :]
    elif case == "x0_inf":
        x0 = x0.copy(); x0[2] = np.inf
    with pytest.raises(ValueError):
        model.simulate(sys, t, u, x0)


def test_simulation_signals_and_frame(paper_params):
    sim = _load_step(paper_params, "paper", extended=True, horizon=0.1, dt=0.01, t_step=0.05)
    np.testing.assert_array_equal(sim["wm"], sim.x[:, 2])
    np.testing.assert_array_equal(sim["T_load"], sim.u[:, 1])
    np.testing.assert_allclose(sim["Vterm"], sim["Vc"] - paper_params.battery.Rs * sim["ia"], rtol=1e-14)
    with pytest.raises(KeyError):
        sim["speed"]
    df = sim.to_frame()
    assert list(df.columns) == ["t_s", "Voc_V", "T_load_Nm", "Vc_V", "ia_A", "wm_rad_s", "SOC", "Vterm_V", "Te_Nm"]
    np.testing.assert_array_equal(df["wm_rad_s"], sim["wm"])


# ------------------------------------------------------------------------ step metrics
def _metrics(p, formulation="paper", T_after=50.0, t_step=2.0, horizon=6.0, dt=1e-3):
    sys = model.unified(p, formulation, extended=True)
    x0, _ = model.equilibrium(sys, np.array([VOC, 0.0]), {"SOC": 1.0})
    t = model.time_grid(horizon, dt, [t_step])
    sim = model.simulate(sys, t, model.step_inputs(t, VOC, 0.0, T_after, t_step), x0)
    return transient.step_metrics(sim, t_step), x0


@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
def test_paper_parameters_give_no_current_overshoot(paper_params, formulation):
    """All unified poles are real: the load step gives no oscillation (contrary to the paper's 6.2
    'lightly underdamped' current).  Final values sit between the quasi-static value (capacitor
    voltage frozen at its pre-step value) and the true equilibrium: the slow RC mode has moved
    only 1 - exp(-4/200) ~ 2 % of the way in 4 s."""
    p = paper_params
    m, x0 = _metrics(p, formulation)
    assert m["overshoot_pct"] < 1e-3
    assert m["ia_oscillation_count"] == 0
    assert m["initial_current_A"] == pytest.approx(x0[1], rel=1e-12)
    b, d = p.battery, p.drivetrain
    ia_eq, wm_eq = _hand_equilibrium(p, 50.0)
    vc0 = VOC - b.Rth * x0[1]                  # capacitor-node voltage before the step
    R = d.Ra + b.Rs
    wm_qs = (d.Kt * vc0 - R * 50.0) / (d.Kt * d.Kv + R * d.Beq)
    gap = wm_qs - wm_eq
    assert gap > 0
    assert 0 < m["final_speed_rad_s"] - wm_eq < gap
    assert m["final_speed_rad_s"] - wm_eq == pytest.approx(gap * np.exp(-4.0 / 200.0), rel=2e-3)
    assert m["final_current_A"] == pytest.approx(ia_eq, rel=1e-3)
    assert m["speed_drop_rad_s"] > 0 and m["soc_change"] < 0
    assert m["vterm_sag_V"] > 0
    assert abs(m["vc_initial_rate_V_s"]) < 1e-3  # a capacitor voltage: no jump at the step


def test_underdamped_drivetrain_overshoots_as_a_second_order_system(paper_params):
    """Rs, Ra small, Beq = 0: T_load -> ia is Kv/(La Jeq) / (s^2 + R/La s + Kt Kv/(La Jeq)) on the fast
    time scale (the big Cth is a short there), so the overshoot is exp(-zeta pi / sqrt(1 - zeta^2))."""
    p = paper_params.replace(Rs=0.002, Ra=0.002, Beq=0.0, La=5e-4)
    d = p.drivetrain
    R = d.Ra + p.battery.Rs
    wn = np.sqrt(d.Kt * d.Kv / (d.La * d.Jeq))
    zeta = R / d.La / (2 * wn)
    expected = 100 * np.exp(-zeta * np.pi / np.sqrt(1 - zeta ** 2))
    poles = np.linalg.eigvals(model.unified(p).A)
    assert np.any(np.abs(poles.imag) > 30)
    for f in model.FORMULATIONS:
        m, _ = _metrics(p, f)
        assert m["overshoot_pct"] == pytest.approx(expected, rel=0.01)
        assert m["ia_oscillation_count"] >= 5
        assert m["settling_time_2pct_s"] == pytest.approx(np.log(50) / (zeta * wn), rel=0.25)
        assert m["peak_current_A"] > 1.5 * m["final_current_A"]


def test_regenerative_step_metrics_mirror_motoring(paper_params):
    up, _ = _metrics(paper_params, T_after=50.0)
    down, _ = _metrics(paper_params, T_after=-50.0)
    assert down["speed_drop_rad_s"] == pytest.approx(-up["speed_drop_rad_s"], rel=1e-9)
    assert down["final_current_A"] - down["initial_current_A"] == pytest.approx(
        -(up["final_current_A"] - up["initial_current_A"]), rel=1e-9)
    assert down["overshoot_pct"] == pytest.approx(up["overshoot_pct"], abs=1e-6)
    assert down["max_speed_rad_s"] - down["initial_speed_rad_s"] == pytest.approx(
        up["initial_speed_rad_s"] - up["min_speed_rad_s"], rel=1e-9)


def test_regenerative_terminal_voltage_rise_is_a_negative_sag(paper_params):
    up, _ = _metrics(paper_params, T_after=50.0)
    down, _ = _metrics(paper_params, T_after=-50.0)
    assert down["vterm_final_V"] > down["vterm_before_V"]  # it did rise
    assert down["vterm_sag_V"] == pytest.approx(-up["vterm_sag_V"], rel=1e-6)


def test_step_metrics_rejects_a_step_outside_the_horizon(paper_params):
    sim = _load_step(paper_params, "paper", horizon=1.0, dt=1e-2)
    for t_step in (-1.0, 0.0, 2.0):
        with pytest.raises(ValueError):
            transient.step_metrics(sim, t_step)


def test_step_metrics_on_the_drivetrain_only_model(paper_params):
    sys = model.drivetrain_only(paper_params)
    t = model.time_grid(3.0, 1e-3, [1.0])
    x0, _ = model.equilibrium(sys, np.array([VOC, 0.0]))
    sim = model.simulate(sys, t, model.step_inputs(t, VOC, 0.0, 50.0, 1.0), x0)
    m = transient.step_metrics(sim, 1.0)
    assert m["overshoot_pct"] < 1e-2


@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
def test_step_metrics_equilibrium_values_by_hand(paper_params, formulation):
    """The post-step equilibrium, horizon-independent: Voc = (Rs + Rth + Ra) ia + Kv wm and
    Kt ia = Beq wm + T_load, solved by hand; the end-of-horizon drop falls short of it while the
    electrochemical mode (Rth Cth = 200 s) is still moving."""
    b, d = paper_params.battery, paper_params.drivetrain
    T0, T1 = 10.0, 60.0
    sys = model.unified(paper_params, formulation, extended=True)
    t = model.time_grid(6.0, 1e-3, [1.0])
    x0, _ = model.equilibrium(sys, np.array([VOC, T0]), {"SOC": 1.0})
    sim = model.simulate(sys, t, model.step_inputs(t, VOC, T0, T1, 1.0), x0)
    m = transient.step_metrics(sim, 1.0)
    R = b.Rs + b.Rth + d.Ra

    def dc(T):
        ia, wm = np.linalg.solve([[R, d.Kv], [d.Kt, -d.Beq]], [VOC, T])
        return ia, wm

    (ia0, wm0), (ia1, wm1) = dc(T0), dc(T1)
    assert m["equilibrium_current_A"] == pytest.approx(ia1, rel=1e-12)
    assert m["equilibrium_speed_rad_s"] == pytest.approx(wm1, rel=1e-12)
    assert m["equilibrium_speed_drop_rad_s"] == pytest.approx(wm0 - wm1, rel=1e-9)
    assert m["equilibrium_vterm_sag_V"] == pytest.approx((b.Rs + b.Rth) * (ia1 - ia0), rel=1e-9)
    assert 0 < m["speed_drop_rad_s"] < 0.9 * m["equilibrium_speed_drop_rad_s"]      # end of horizon: short of it
    # a simulation without its system (built by hand) gives the horizon metrics only
    bare = model.Simulation(t=sim.t, u=sim.u, x=sim.x, y=sim.y, inputs=sim.inputs, states=sim.states,
                            outputs=sim.outputs)
    assert "equilibrium_current_A" not in transient.step_metrics(bare, 1.0)


def _sequential(Ad, d, x0):
    """The recurrence x[k+1] = Ad x[k] + d[k] as a plain loop in extended precision (reference)."""
    A, out, xi = Ad.astype(np.longdouble), np.empty(d.shape, np.longdouble), x0.astype(np.longdouble)
    for k, dk in enumerate(d.astype(np.longdouble)):
        xi = A @ xi + dk
        out[k] = xi
    return out


@pytest.mark.parametrize("case", ["unified", "jordan", "unstable"])
def test_block_recurrence_equals_the_sequential_loop(paper_params, case):
    """The vectorised block scheme against the step-by-step loop, including a defective matrix (a
    double pole, Jordan block: no eigenvector basis) and a growing mode."""
    from model.core.zoh import phi_matrices, recurrence

    if case == "unified":
        A = np.asarray(model.unified(paper_params).A)
    elif case == "jordan":
        A = np.array([[-2.0, 1.0, 0.0], [0.0, -2.0, 1.0], [0.0, 0.0, 0.0]])
    else:
        A = np.array([[0.3, 1.0], [0.0, -5.0]])
    Ad, phi1 = phi_matrices(A, 1e-3 if case != "unified" else 1e-4)
    rng = np.random.default_rng(1)
    n_steps = 150_000 if case == "unified" else 20_000
    d = rng.normal(size=(n_steps, A.shape[0])) * 1e-3 + 1e-3      # a random drive with a bias (drift)
    x0 = rng.normal(size=A.shape[0])
    got, ref = recurrence(Ad, d, x0), _sequential(Ad, d, x0)
    scale = np.abs(ref).max(axis=0).astype(float)
    assert np.max(np.abs(got - ref.astype(float)) / scale) < 1e-13


def test_long_run_keeps_the_soc_integral_precise(paper_params):
    """3e5 exact ZOH steps: the SOC deviation equals the exactly integrated charge to ~1e-14 relative
    (the block scheme's long sums run in extended precision)."""
    sys = model.unified(paper_params, "paper", extended=True)
    t = model.time_grid(30.0, 1e-4, [1.0])
    x0, _ = model.equilibrium(sys, np.array([VOC, 10.0]), {"SOC": 1.0})
    sim = model.simulate(sys, t, model.step_inputs(t, VOC, 10.0, 60.0, 1.0), x0)
    q = model.analysis.energy.charge_drawn(sim)
    dsoc = sim["SOC"] - sim["SOC"][0]
    expected = -q / paper_params.battery.Qnom
    assert np.max(np.abs(dsoc - expected)) <= 1e-13 * abs(expected[-1]) + 4 * np.finfo(float).eps


def test_agrees_with_forced_response_on_a_long_horizon(paper_params):
    """1e5 steps of the unified model under random piecewise-constant inputs: python-control's
    own ZOH simulation of the same system agrees to 1e-9 relative (the issue's bar), states and outputs."""
    sys = model.unified(paper_params, "paper", extended=True)
    n = 100_000
    t = np.linspace(0.0, n * 1e-4, n + 1)
    rng = np.random.default_rng(7)
    u = np.repeat(np.column_stack([VOC + rng.normal(0, 5, n // 1000 + 1), rng.normal(0, 60, n // 1000 + 1)]),
                  1000, axis=0)[:t.size]
    x0 = model.initial_state_vector(paper_params)
    sim = model.simulate(sys, t, u, x0)
    ref = ct.forced_response(ct.c2d(sys.ct, 1e-4, "zoh"), T=t, U=u.T, X0=x0)
    for got, want in ((sim.x, ref.states.T), (sim.y, ref.outputs.T)):
        err = np.max(np.abs(got - want), axis=0) / np.max(np.abs(want), axis=0)
        assert np.all(err < 1e-9), err


def _triangular_pair(a, b, t, u0, x0):
    """Exact response of x0' = a x0 + x1, x1' = b x1 + u0 (constant u0) by hand, stable for b -> a:
    the coupling term e^{a t} (e^{(b-a) t} - 1)/(b - a) is written with expm1 (t e^{a t} at b = a)."""
    x1ss = -u0 / b
    x1 = x1ss + (x0[1] - x1ss) * np.exp(b * t)
    d = (b - a) * t
    phi = np.exp(a * t) * t * np.where(d == 0, 1.0, np.expm1(d) / np.where(d == 0, 1.0, d))
    x0t = np.exp(a * t) * x0[0] + x1ss * np.expm1(a * t) / a + (x0[1] - x1ss) * phi
    return np.column_stack([x0t, x1])


@pytest.mark.parametrize("split", [0.0, 1e-9, 1e-4])
def test_double_and_nearly_double_poles_are_exact(split):
    """A critically damped pair (a Jordan block: no eigenvector basis) and pairs split by 1e-9 and
    1e-4 relative: the blocked scheme uses no eigen-decomposition, so each is exact to rounding,
    over a long run (5e4 steps) with outputs that mix states and feedthrough.  (The reference is
    written by hand: scipy's expm itself loses ~5e-10 on the pair split by 1e-9.)"""
    A = np.array([[-2.0, 1.0], [0.0, -2.0 * (1 + split)]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[1.0, 0.0], [0.5, 1.0]])
    D = np.array([[0.0], [2.0]])
    sys = ct.ss(A, B, C, D)
    t = np.linspace(0.0, 50.0, 50_001)
    x0, u0 = np.array([1.0, -0.5]), np.array([3.0])
    sim = model.simulate(sys, t, np.full((t.size, 1), u0[0]), x0)
    exact = _triangular_pair(A[0, 0], A[1, 1], t, u0[0], x0)
    np.testing.assert_allclose(sim.x, exact, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(sim.y, exact @ C.T + u0 @ D.T, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("outputs", ["states first", "no state first", "a state later"])
def test_outputs_in_any_order_with_feedthrough_on_a_broken_grid(paper_params, outputs):
    """Outputs that are the leading states share their memory; any other arrangement is computed
    alongside; the result equals C x + D u sample by sample, also across runs of different steps."""
    base = model.unified(paper_params, "paper")
    A, B = np.asarray(base.A), np.asarray(base.B)
    C = {"states first": np.vstack([np.eye(4), [[1.0, -0.04, 0, 0]]]),
         "no state first": np.array([[1.0, -0.04, 0, 0], [0, 0, 1.0, 0]]),
         "a state later": np.array([[2.0, 0, 0, 0], [0, 1.0, 0, 0]])}[outputs]
    D = np.zeros((C.shape[0], 2))
    D[-1] = [0.25, -0.5]
    sys = ct.ss(A, B, C, D)
    t = np.concatenate([np.linspace(0, 1, 1001), np.linspace(1.0005, 2, 200), [2.25]])
    rng = np.random.default_rng(3)
    u = np.column_stack([VOC + rng.normal(0, 3, t.size), rng.normal(0, 40, t.size)])
    sim = model.simulate(sys, t, u, model.initial_state_vector(paper_params))
    np.testing.assert_allclose(sim.y, sim.x @ C.T + u @ D.T, rtol=1e-13, atol=1e-12)
    x = [model.initial_state_vector(paper_params)]
    for k, h in enumerate(np.diff(t)):     # step by step, one exact discretisation per step
        E = scipy.linalg.expm(np.block([[A, B], [np.zeros((2, 6))]]) * h)
        x.append(E[:4, :4] @ x[-1] + E[:4, 4:] @ u[k])
    np.testing.assert_allclose(sim.x, np.array(x), rtol=1e-11, atol=1e-9)
    assert not sim.x.flags.writeable and not sim.y.flags.writeable


def test_a_stretch_radau_cannot_solve_falls_back_to_bdf_and_is_recorded():
    """The control study's saturation pulse at La = 1 uH (a 5e5 rad/s current loop, Cth = 1e7 F):
    Radau's Newton iteration overflows after the release; BDF solves that stretch.  The result is
    physical: back at the pre-pulse equilibrium, the voltage limit held, SOC falling by the charge
    drawn (to the solver's tolerance), and the fallback named in meta."""
    p, fast, x0, t, u, bdf = stiff_pulse()
    sim = model.simulate(fast, t, u, x0, rtol=1e-6, atol=1e-6)
    fb = sim.meta["BDF_fallback"]
    assert len(fb) >= 1 and all(f["t_start_s"] >= 1.1 - 1e-12 for f in fb) and fb[0]["reason"]
    assert sim["wm"][-1] == pytest.approx(370.0, rel=1e-6) and sim["ia"][-1] == pytest.approx(x0[2], rel=1e-6)
    assert np.all(np.abs(sim["Va"]) <= sim["Vterm"] * (1 + 1e-12))
    charge = np.sum(sim["iL"][:-1] * np.diff(sim.t))                      # rectangle rule on the output grid
    assert (sim["SOC"][0] - sim["SOC"][-1]) * p.battery.Qnom == pytest.approx(charge, rel=2e-3)
    assert "BDF_fallback" not in bdf.meta and bdf.meta["solver"] == "BDF"
    np.testing.assert_allclose(sim["wm"], bdf["wm"], rtol=1e-4)           # Radau + BDF agrees with BDF alone
