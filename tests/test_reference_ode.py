"""Independent reference: the unified model's exact simulation against a Radau integration of the
paper's circuit equations, written here from Section 4 and not through the model's matrices.

Paper circuit (Section 4.3, Figure 3): a capacitor node fed from Voc through Rth, then Rs::

    Cth dVc/dt = (Voc - Vc)/Rth - ia          KCL at the capacitor node (iL = ia)
    Vterm      = Vc - Rs ia                    terminal voltage = motor voltage Va
    La  dia/dt = Vterm - Ra ia - Kv wm         KVL, armature
    Jeq dwm/dt = Kt ia - T_load - Beq wm       Newton, shaft
        dSOC/dt = -ia / Qnom,  Qnom = 3600 Qnom_Ah

Series Thevenin circuit (Voc, Rs and one Rth || Cth pair in series), its own KCL/KVL::

    Cth dVrc/dt = ia - Vrc/Rth                 KCL at the RC pair
    Vterm       = Voc - Vrc - Rs ia            KVL around the battery
    (armature, shaft and SOC as above)

``model.core.simulate`` (exact zero-order hold) is compared at its sample times with
``solve_ivp(method="Radau", rtol=1e-11)``, dense output, integrated segment by segment so that an
input step is a segment boundary, never inside a Radau step.

Numerical note.  Radau integrates the deviation ``dx = x - x(segment start)`` (same right-hand
side, evaluated at ``x_start + dx``), so its relative tolerance applies to how far each signal
moves, not to its absolute level: Vc moves by ~1e-5 V on top of 400 V in the stiff case, where
``rtol * 400 V`` would swamp the motion.  ``atol`` is per state (V, A, rad/s, 1).

Agreement metric: ``max |sim - ref| / (max ref - min ref)`` per signal over the horizon.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import cumulative_simpson, solve_ivp

ROOT = Path(__file__).resolve().parents[1]
try:
    import model
except ImportError:  # running plain `pytest` without an installed project
    sys.path.insert(0, str(ROOT))
    import model
from studies.settings import load_parameters

CONFIG = ROOT / "config" / "paper.yaml"

RTOL = 1e-11
ATOL = np.array([1e-12, 1e-10, 1e-10, 1e-15])   # Vc [V], ia [A], wm [rad/s], SOC [-]
REL_TOL = 1e-7                                  # max abs error / signal range
SIGNALS = ("Vc", "ia", "wm", "SOC", "Vterm", "Te")
DT = 1e-3                                       # sample step of the exact simulation [s]


@pytest.fixture(scope="module")
def p():
    return load_parameters(CONFIG)


# --------------------------------------------------------------------------------------------
# the reference: the circuit equations, by hand
# --------------------------------------------------------------------------------------------

def circuit_rhs(p, formulation, Voc, T_load):
    """d/dt [Vc, ia, wm, SOC] of the paper's or the series Thevenin circuit, inputs held constant."""
    b, d = p.battery, p.drivetrain
    Qnom = 3600.0 * b.Qnom_Ah

    if formulation == "paper":
        def f(t, x):
            Vc, ia, wm, _ = x
            Vterm = Vc - b.Rs * ia
            return np.array([
                ((Voc - Vc) / b.Rth - ia) / b.Cth,
                (Vterm - d.Ra * ia - d.Kv * wm) / d.La,
                (d.Kt * ia - T_load - d.Beq * wm) / d.Jeq,
                -ia / Qnom,
            ])
    elif formulation == "thevenin":
        def f(t, x):
            Vrc, ia, wm, _ = x
            Vterm = Voc - Vrc - b.Rs * ia
            return np.array([
                (ia - Vrc / b.Rth) / b.Cth,
                (Vterm - d.Ra * ia - d.Kv * wm) / d.La,
                (d.Kt * ia - T_load - d.Beq * wm) / d.Jeq,
                -ia / Qnom,
            ])
    else:
        raise ValueError(formulation)
    return f


def circuit_vterm(p, formulation, x, Voc):
    Vc, ia = x[..., 0], x[..., 1]
    if formulation == "paper":
        return Vc - p.battery.Rs * ia
    return Voc - Vc - p.battery.Rs * ia


def equilibrium_by_hand(p, formulation, Voc, T_load, SOC=1.0):
    """Steady state of the circuit: dVc = dia = dwm = 0 (SOC drifts)."""
    b, d = p.battery, p.drivetrain
    # Voc = (Rth + Rs + Ra) ia + Kv wm  and  Kt ia = Beq wm + T_load
    ia = (Voc + d.Kv * T_load / d.Beq) / (b.Rth + b.Rs + d.Ra + d.Kv * d.Kt / d.Beq)
    wm = (d.Kt * ia - T_load) / d.Beq
    vrc = b.Rth * ia
    return np.array([Voc - vrc if formulation == "paper" else vrc, ia, wm, SOC])


def radau_reference(p, formulation, segments, x0, t, max_step=np.inf):
    """States at the times ``t`` by Radau, one integration per constant-input segment.

    ``segments``: ``[(t_start, t_end, Voc, T_load), ...]`` contiguous; a sample at a boundary
    belongs to the later segment (zero-order hold: ``u[k]`` acts on ``[t[k], t[k+1])``), and its
    state is the end point of the earlier one (states are continuous).
    """
    X = np.full((t.size, 4), np.nan)
    x = np.asarray(x0, float)
    for j, (ta, tb, Voc, T_load) in enumerate(segments):
        f = circuit_rhs(p, formulation, Voc, T_load)
        base = x.copy()
        sol = solve_ivp(lambda s, dx: f(s, base + dx), (ta, tb), np.zeros(4), method="Radau",
                        rtol=RTOL, atol=ATOL, dense_output=True, max_step=max_step)
        assert sol.success, sol.message
        last = j == len(segments) - 1
        sel = (t >= ta) & ((t < tb) | last)
        X[sel] = base + sol.sol(t[sel]).T
        X[t == ta] = x                  # exact start point
        x = base + sol.y[:, -1]
        if last:
            X[t == tb] = x              # exact end point (a Radau step end)
    assert not np.isnan(X).any()
    return X


def inputs_on_grid(segments, t):
    u = np.empty((t.size, 2))
    for ta, _, Voc, T_load in segments:
        u[t >= ta] = (Voc, T_load)
    return u


def simulate_scenario(p, formulation, segments, x0, dt=DT, extended=True):
    """The model's exact simulation on a grid that has every input step as a sample time."""
    t = model.time_grid(segments[-1][1], dt, breakpoints=[s[0] for s in segments[1:]])
    for s in segments[1:]:
        assert s[0] in t
    return model.simulate(model.unified(p, formulation, extended=extended), t, inputs_on_grid(segments, t), x0)


def compare(p, formulation, segments, x0, dt=DT, max_step=np.inf):
    """Exact simulation vs Radau: (relative errors per signal, sim, reference outputs)."""
    sim = simulate_scenario(p, formulation, segments, x0, dt)
    t, u = sim.t, sim.u
    X = radau_reference(p, formulation, segments, x0, t, max_step=max_step)
    ref = {"Vc": X[:, 0], "ia": X[:, 1], "wm": X[:, 2], "SOC": X[:, 3],
           "Vterm": circuit_vterm(p, formulation, X, u[:, 0]), "Te": p.drivetrain.Kt * X[:, 1]}
    errors = {}
    for name in SIGNALS:
        span = np.ptp(ref[name])
        assert span > 0, f"{name} does not move: the comparison would be vacuous"
        errors[name] = float(np.max(np.abs(sim[name] - ref[name])) / span)
    return errors, sim, ref


def scenario(p, formulation, name):
    """(segments, x0) of the named scenario, built from the circuit, not from the model."""
    Voc, s = p.battery.Voc, p.initial_state
    if name == "startup":        # paper initial state: Vc = Voc (at rest), ia = wm = 0, SOC = 1
        x0 = np.array([s.Vc if formulation == "paper" else Voc - s.Vc, s.ia, s.wm, s.SOC])
        return [(0.0, 2.0, Voc, 0.0)], x0
    x0 = equilibrium_by_hand(p, formulation, Voc, 0.0)
    if name == "load_step":
        return [(0.0, 1.0, Voc, 0.0), (1.0, 4.0, Voc, 50.0)], x0
    if name == "regen":
        return [(0.0, 1.0, Voc, 0.0), (1.0, 4.0, Voc, -50.0)], x0
    if name == "voc_step":
        return [(0.0, 1.0, Voc, 0.0), (1.0, 4.0, Voc + 10.0, 0.0)], x0
    raise ValueError(name)


def _fmt(errors):
    return ", ".join(f"{k} {v:.2e}" for k, v in errors.items())


# --------------------------------------------------------------------------------------------
# the unified model against the circuit ODE
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("formulation", model.FORMULATIONS)
@pytest.mark.parametrize("name", ["startup", "load_step", "regen", "voc_step"])
def test_unified_matches_circuit_ode(p, formulation, name):
    segments, x0 = scenario(p, formulation, name)
    errors, _, _ = compare(p, formulation, segments, x0)
    assert max(errors.values()) < REL_TOL, f"{formulation}/{name}: {_fmt(errors)}"


@pytest.mark.parametrize("formulation", model.FORMULATIONS)
@pytest.mark.parametrize("name", ["startup", "load_step"])
def test_stiff_parameters_match_circuit_ode(p, formulation, name):
    """La = 1e-6 H (electrical pole ~ -9e4 1/s) and Cth = 1e7 F (RC time constant 2e5 s):
    ZOH is exact whatever the stiffness, and must still match Radau."""
    ps = p.replace(La=1e-6, Cth=1e7)
    lam = np.linalg.eigvals(model.unified_matrices(ps, formulation)[0])
    nonzero = np.abs(lam[np.abs(lam) > 0])
    assert nonzero.max() / nonzero.min() > 1e9          # genuinely stiff
    segments, x0 = scenario(ps, formulation, name)
    errors, _, _ = compare(ps, formulation, segments, x0)
    assert max(errors.values()) < REL_TOL, f"stiff {formulation}/{name}: {_fmt(errors)}"


def test_initial_state_mapping(p):
    """The configured (paper-convention) initial state maps to both formulations as the circuit says."""
    for formulation in model.FORMULATIONS:
        np.testing.assert_array_equal(model.initial_state_vector(p, formulation),
                                      scenario(p, formulation, "startup")[1])


@pytest.mark.parametrize("formulation", model.FORMULATIONS)
@pytest.mark.parametrize("T_load", [0.0, 50.0, -50.0])
def test_equilibrium_matches_hand_formula(p, formulation, T_load):
    x_eq, drift = model.equilibrium(model.unified(p, formulation), [p.battery.Voc, T_load], {"SOC": 1.0})
    ref = equilibrium_by_hand(p, formulation, p.battery.Voc, T_load)
    np.testing.assert_allclose(x_eq, ref, rtol=1e-12, atol=1e-12)
    assert drift["SOC"] == pytest.approx(-ref[1] / (3600.0 * p.battery.Qnom_Ah), rel=1e-12)
    # and it is a rest point of the circuit
    f = circuit_rhs(p, formulation, p.battery.Voc, T_load)(0.0, ref)
    assert np.max(np.abs(f[:3])) < 1e-6


@pytest.mark.parametrize("name", ["startup", "load_step", "regen"])
def test_formulations_agree_for_constant_voc(p, name):
    """Constant Voc: one circuit through Vc_paper = Voc - Vrc; ia, wm, SOC and Vterm coincide."""
    sims = {f: simulate_scenario(p, f, *scenario(p, f, name)) for f in model.FORMULATIONS}
    a, b = sims["paper"], sims["thevenin"]
    Voc = p.battery.Voc
    assert np.max(np.abs(a["Vc"] - (Voc - b["Vc"]))) < 1e-9
    for sig in ("ia", "wm", "SOC", "Vterm"):
        span = np.ptp(a[sig])
        assert np.max(np.abs(a[sig] - b[sig])) / span < 1e-9, sig


def test_voc_step_formulations_differ(p):
    """A Voc step is where the formulations part: each follows its own circuit (checked above)
    and their speeds differ by a large, computed amount.

    Thevenin: the step reaches the terminals at once, wm rises by ~Kt dVoc / (Kt Kv + Beq R)
    within a few mechanical time constants.  Paper: Voc reaches the node only through Rth Cth
    (~200 s), so wm has barely moved by the end of the 3 s after the step.
    """
    res = {f: compare(p, f, *scenario(p, f, "voc_step")) for f in model.FORMULATIONS}
    for f, (errors, _, _) in res.items():
        assert max(errors.values()) < REL_TOL, f"{f}: {_fmt(errors)}"
    ref_p, ref_t = res["paper"][2], res["thevenin"][2]
    d = p.drivetrain
    b = p.battery
    dV = 10.0
    R = b.Rth + b.Rs + d.Ra
    dwm_final = d.Kt * dV / (d.Kt * d.Kv + d.Beq * R)      # both circuits' eventual speed rise
    rise_t = ref_t["wm"][-1] - ref_t["wm"][0]
    rise_p = ref_p["wm"][-1] - ref_p["wm"][0]
    gap = np.max(np.abs(ref_t["wm"] - ref_p["wm"]))
    # Thevenin is within 1 % of the full rise after 3 s; the paper circuit is far from it
    assert rise_t == pytest.approx(dwm_final, rel=1e-2)
    assert 0 < rise_p < 0.1 * dwm_final
    assert gap > 0.9 * dwm_final > 8.0                       # rad/s, ~1e9 times the agreement tolerance
    # the model's own trajectories show the same gap
    sim_gap = np.max(np.abs(res["thevenin"][1]["wm"] - res["paper"][1]["wm"]))
    assert sim_gap == pytest.approx(gap, rel=1e-9)


# --------------------------------------------------------------------------------------------
# closed forms
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("formulation", model.FORMULATIONS)
@pytest.mark.parametrize("I", [100.0, -50.0])
def test_battery_current_step_closed_form(p, formulation, I):
    """Battery at rest, load current step I at t = 0:
    V_rc = Rth I (1 - exp(-t/(Rth Cth))), SOC = SOC0 - I t / Qnom, Vterm = Voc - V_rc - Rs I."""
    b = p.battery
    tau = b.Rth * b.Cth
    t = np.concatenate([np.linspace(0.0, 5 * tau, 501), [7.3 * tau]])   # non-uniform last step
    u = np.column_stack([np.full(t.size, b.Voc), np.full(t.size, I)])
    v_rc = b.Rth * I * (1.0 - np.exp(-t / tau))
    soc = 1.0 - I * t / (3600.0 * b.Qnom_Ah)
    vterm = b.Voc - v_rc - b.Rs * I
    vc0 = b.Voc if formulation == "paper" else 0.0
    sim = model.simulate(model.battery_only(p, formulation), t, u, [vc0, 1.0])
    vc = sim["Vc"] if formulation == "thevenin" else b.Voc - sim["Vc"]
    scale = abs(b.Rth * I)
    assert np.max(np.abs(vc - v_rc)) / scale < 1e-11
    assert np.max(np.abs(sim["SOC"] - soc)) / np.ptp(soc) < 1e-12
    assert np.max(np.abs(sim["Vterm"] - vterm)) / scale < 1e-11


@pytest.mark.parametrize("formulation", model.FORMULATIONS)
def test_soc_drift_at_steady_load_closed_form(p, formulation):
    """At equilibrium under 50 N m, ia is constant and SOC falls linearly: SOC = 1 - ia_eq t / Qnom."""
    x0 = equilibrium_by_hand(p, formulation, p.battery.Voc, 50.0)
    t = model.time_grid(3600.0, 10.0)
    u = np.column_stack([np.full(t.size, p.battery.Voc), np.full(t.size, 50.0)])
    sim = model.simulate(model.unified(p, formulation), t, u, x0)
    soc = 1.0 - x0[1] * t / (3600.0 * p.battery.Qnom_Ah)
    assert np.max(np.abs(sim["SOC"] - soc)) / np.ptp(soc) < 1e-10
    np.testing.assert_allclose(sim["ia"], x0[1], rtol=1e-9)


@pytest.mark.parametrize("formulation", model.FORMULATIONS)
@pytest.mark.parametrize("name", ["startup", "load_step", "regen"])
def test_soc_is_the_charge_integral(p, formulation, name):
    """SOC(t) = SOC0 - (1/Qnom) int_0^t ia dt, the integral by Simpson's rule on a fine grid,
    one piece per input segment (ia is smooth inside each)."""
    segments, x0 = scenario(p, formulation, name)
    sim = simulate_scenario(p, formulation, segments, x0, dt=1e-4, extended=False)
    t = sim.t
    charge = np.empty(t.size)
    q = 0.0
    for j, (ta, tb, _, _) in enumerate(segments):
        sel = (t >= ta) & (t <= tb)
        piece = cumulative_simpson(sim["ia"][sel], x=t[sel], initial=0.0)
        charge[sel] = q + piece
        q += piece[-1]
    soc = x0[3] - charge / (3600.0 * p.battery.Qnom_Ah)
    assert np.max(np.abs(sim["SOC"] - soc)) / np.ptp(soc) < 1e-9
