"""Tests of the model core: subsystems composed by name, one simulation API for linear and nonlinear
systems, linearisation, and energy balances read from the subsystems' own declarations.

Independent references: the hand-written Fig. 3 oracle (conftest), closed-form solutions, the exact
LTI simulation against the nonlinear integrator, and energy conservation.
"""

from __future__ import annotations

import warnings

import control as ct
import numpy as np
import pytest

import model
from conftest import assert_equal_to_rounding, fig3_matrices
from model.analysis import energy
from model.core import subsystems
from model.core.statespace import EXTRA_OUTPUT_SIGNALS, UNIFIED_CONNECTIONS, UNIFIED_INPUTS, UNIFIED_OUTPUTS

VOC = 400.0


def _nonlinear_unified(p, formulation, ocv=None):
    """The nonlinear battery (constant parameters) composed with the drivetrain, as the LTI model is."""
    inputs = dict(UNIFIED_INPUTS) if ocv is None else {"T_load": "drivetrain.T_load"}
    return model.compose([subsystems.nonlinear_battery(p, formulation, ocv=ocv), subsystems.drivetrain(p)],
                         UNIFIED_CONNECTIONS, inputs, dict(UNIFIED_OUTPUTS, **EXTRA_OUTPUT_SIGNALS),
                         states=model.STATES, name=f"nonlinear_{formulation}")


def _step(sys, p, horizon=4.0, dt=1e-3, T0=20.0, T1=70.0, t_step=0.5):
    t = model.time_grid(horizon, dt, [t_step])
    u = model.step_inputs(t, VOC, T0, T1, t_step)
    if sys.ninputs == 1:
        u = u[:, 1:]
    x0, _ = model.equilibrium(model.unified(p, sys.info.get("formulation", "paper")), np.array([VOC, T0]),
                              {"SOC": 0.9})
    return t, u, x0


# ------------------------------------------------------------------------------ subsystems
def test_subsystems_are_systems_around_python_control_ones_with_named_signals(paper_params):
    bat = model.battery(paper_params, "paper")
    dt = model.drivetrain(paper_params)
    assert isinstance(bat, model.System) and isinstance(dt, model.System)
    assert isinstance(bat.ct, ct.StateSpace) and isinstance(dt.ct, ct.StateSpace) and bat.is_linear
    assert bat.input_labels == ["Voc", "iL"] and {"Vterm", "Vc", "SOC"} <= set(bat.output_labels)
    assert dt.input_labels == ["Va", "T_load"] and {"ia", "wm", "Te"} <= set(dt.output_labels)
    # the drivetrain's equations: La dia/dt = Va - Ra ia - Kv wm, Jeq dwm/dt = Kt ia - Beq wm - T_load
    d = paper_params.drivetrain
    np.testing.assert_array_equal(dt.A, [[-d.Ra / d.La, -d.Kv / d.La], [d.Kt / d.Jeq, -d.Beq / d.Jeq]])
    np.testing.assert_array_equal(dt.B, [[1 / d.La, 0], [0, -1 / d.Jeq]])


@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
def test_plain_interconnect_of_the_subsystems_is_the_unified_model(paper_params, formulation):
    """A user joining the subsystems with python-control alone gets the paper's model (state order aside)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sys = ct.interconnect([model.battery(paper_params, formulation).ct, model.drivetrain(paper_params).ct],
                              connections=[list(c) for c in UNIFIED_CONNECTIONS], inplist=list(UNIFIED_INPUTS.values()),
                              outlist=["battery.Vc", "drivetrain.ia", "drivetrain.wm", "battery.SOC"])
    A0, B0 = fig3_matrices(paper_params, formulation)
    perm = [0, 2, 3, 1]   # interconnect's order [Vc, SOC, ia, wm] -> [Vc, ia, wm, SOC]
    assert_equal_to_rounding(np.asarray(sys.A)[np.ix_(perm, perm)], A0)
    assert_equal_to_rounding(np.asarray(sys.B)[perm], B0)


@pytest.mark.parametrize("include_Rs", [False, True])
def test_drivetrain_only_is_the_same_drivetrain_with_an_ideal_or_stiff_source(paper_params, include_Rs):
    b, d = paper_params.battery, paper_params.drivetrain
    R = d.Ra + (b.Rs if include_Rs else 0.0)
    sys = model.drivetrain_only(paper_params, include_Rs=include_Rs)
    assert_equal_to_rounding(sys.A, [[-R / d.La, -d.Kv / d.La], [d.Kt / d.Jeq, -d.Beq / d.Jeq]])
    assert_equal_to_rounding(sys.B, [[1 / d.La, 0], [0, -1 / d.Jeq]])
    assert sys.parts == ("source", "drivetrain")


def test_compose_rejects_bad_wiring(paper_params):
    parts = [model.battery(paper_params), model.drivetrain(paper_params)]
    with pytest.raises(ValueError, match="drivetrain.Vx"):
        model.compose(parts, [("drivetrain.Vx", "battery.Vterm")], UNIFIED_INPUTS, UNIFIED_OUTPUTS)
    with pytest.raises(ValueError, match="permutation"):
        model.compose(parts, UNIFIED_CONNECTIONS, UNIFIED_INPUTS, UNIFIED_OUTPUTS, states=["Vc", "ia", "wm"])
    with pytest.raises(ValueError, match="distinct"):
        model.compose([parts[0], parts[0]], [], {}, {})


def test_composition_keeps_every_subsystem_signal(paper_params):
    sys = model.unified(paper_params, "paper", extended=True)
    t, u, x0 = _step(sys, paper_params)
    sim = model.simulate(sys, t, u, x0)
    np.testing.assert_array_equal(sim.signal("battery.iL"), sim["ia"])          # iL = ia
    np.testing.assert_allclose(sim.signal("drivetrain.Va"), sim["Vterm"], rtol=1e-15)   # Va = Vterm
    np.testing.assert_array_equal(sim.signal("battery.Voc"), u[:, 0])
    with pytest.raises(KeyError, match="battery.Vx"):
        sim.signal("battery.Vx")


# ------------------------------------------------------------------------------ nonlinear
@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
@pytest.mark.parametrize("point", [(0.0, 0.0, 0.0, 1.0), (390.0, 120.0, 300.0, 0.7)])
def test_nonlinear_battery_with_constant_parameters_linearises_to_the_unified_model(paper_params, formulation, point):
    nl = _nonlinear_unified(paper_params, formulation)
    assert not nl.is_linear and isinstance(nl.ct, ct.NonlinearIOSystem)
    lin = model.linearize(nl, np.array(point), np.array([VOC, 25.0]))
    ref = model.unified(paper_params, formulation, extended=True)
    for m in "ABCD":
        assert_equal_to_rounding(getattr(lin, m), getattr(ref, m), err_msg=m)
    assert_equal_to_rounding(lin.A, fig3_matrices(paper_params, formulation)[0])
    assert lin.state_labels == ref.state_labels and lin.output_labels == ref.output_labels
    # and the analysis functions take the linearisation
    np.testing.assert_allclose(np.sort(model.modes(lin)["real"]), np.sort(model.modes(ref)["real"]), rtol=1e-12)
    assert model.bandwidth(lin, "T_load", "wm") == pytest.approx(model.bandwidth(ref, "T_load", "wm"), rel=1e-10)


@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
def test_nonlinear_simulation_agrees_with_the_exact_lti_one(paper_params, formulation):
    nl = _nonlinear_unified(paper_params, formulation)
    lti = model.unified(paper_params, formulation, extended=True)
    t, u, x0 = _step(lti, paper_params)
    exact = model.simulate(lti, t, u, x0)
    errs = {}
    for rtol in (1e-6, 1e-9):
        sim = model.simulate(nl, t, u, x0, rtol=rtol, atol=rtol)
        assert sim.outputs == exact.outputs and sim.states == exact.states
        assert sim.meta["solver"] == "Radau" and sim.meta["rtol"] == rtol
        errs[rtol] = max(np.max(np.abs(sim[k] - exact[k])) / np.ptp(exact[k]) for k in ("ia", "wm", "Vterm", "SOC"))
    assert errs[1e-9] < 1e-7            # within the solver tolerance, relative to each excursion
    assert errs[1e-9] < errs[1e-6]      # and the tolerance is the one in force
    # the state near its full size keeps its precision (deviation integrated)
    assert np.max(np.abs(sim["SOC"] - exact["SOC"])) < 1e-12


def test_nonlinear_equilibrium_equals_the_linear_one(paper_params):
    for f in model.FORMULATIONS:
        x_nl, drift_nl = model.equilibrium(_nonlinear_unified(paper_params, f), np.array([VOC, 50.0]), {"SOC": 0.8})
        x_l, drift_l = model.equilibrium(model.unified(paper_params, f), np.array([VOC, 50.0]), {"SOC": 0.8})
        np.testing.assert_allclose(x_nl, x_l, rtol=1e-12)
        assert drift_nl["SOC"] == pytest.approx(drift_l["SOC"], rel=1e-12)


def test_a_user_built_nlsys_simulates_through_the_same_api():
    """dx/dt = -k x^2 (no subsystems, no declarations): x(t) = x0 / (1 + k x0 t)."""
    k = 3.0
    sys = ct.nlsys(lambda t, x, u, params: -k * x ** 2 + u, lambda t, x, u, params: x, states=["x"], inputs=["u"],
                   outputs=["y"], name="riccati")
    t = np.linspace(0.0, 2.0, 201)
    sim = model.simulate(sys, t, np.zeros((t.size, 1)), np.array([2.0]), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(sim["y"], 2.0 / (1 + k * 2.0 * t), rtol=1e-8)
    lin = model.linearize(sys, np.array([2.0]), np.array([0.0]))
    assert lin.A[0, 0] == pytest.approx(-2 * k * 2.0, rel=1e-14)         # complex step: exact
    with pytest.raises(ValueError, match="declares no energy"):
        energy.energy_balance(sim)


def test_ocv_curve_enters_the_linearisation(paper_params):
    """With OCV(SOC) = V0 + k SOC the Thevenin armature equation gains k/La on SOC."""
    V0, k = 360.0, 50.0
    nl = _nonlinear_unified(paper_params, "thevenin", ocv=lambda soc: V0 + k * soc)
    assert nl.input_labels == ["T_load"]
    lin = model.linearize(nl, np.array([1.0, 100.0, 300.0, 0.8]), np.array([25.0]))
    La = paper_params.drivetrain.La
    A_expected = fig3_matrices(paper_params, "thevenin")[0].copy()
    A_expected[1, 3] = k / La
    np.testing.assert_allclose(lin.A, A_expected, rtol=1e-14, atol=0)
    # OCV as a nonlinear curve: falls back from complex step (np.interp is real only) to differences
    soc_grid, ocv_grid = np.array([0.0, 0.5, 1.0]), np.array([300.0, 380.0, 400.0])
    nl2 = _nonlinear_unified(paper_params, "thevenin", ocv=lambda s: np.interp(s, soc_grid, ocv_grid))
    lin2 = model.linearize(nl2, np.array([1.0, 100.0, 300.0, 0.8]), np.array([25.0]))
    assert lin2.A[1, 3] == pytest.approx((400.0 - 380.0) / 0.5 / La, rel=1e-6)   # the curve's slope at 0.8


# ------------------------------------------------------------------------------ energy by declarations
@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
def test_energy_from_the_simulation_alone_equals_the_parameter_form(paper_params, formulation):
    sys = model.unified(paper_params, formulation, extended=True)
    t, u, x0 = _step(sys, paper_params)
    sim = model.simulate(sys, t, u, x0)
    a, b = energy.energy_balance(sim), energy.energy_balance(sim, paper_params, formulation)
    assert list(a) == list(b)
    for key in a:
        assert a[key] == pytest.approx(b[key], rel=1e-12, abs=1e-12), key
    assert abs(a["relative_residual"]) < 1e-11


def test_drivetrain_only_and_battery_only_balance_from_their_own_declarations(paper_params):
    """Ideal source + drivetrain: source = Rs + Ra + friction + load + stores; the battery alone,
    driven by a current, books its open terminal port as a sink."""
    for include_Rs in (False, True):
        sys = model.drivetrain_only(paper_params, include_Rs)
        t = model.time_grid(3.0, 1e-3, [0.5])
        x0, _ = model.equilibrium(sys, np.array([VOC, 10.0]))
        sim = model.simulate(sys, t, model.step_inputs(t, VOC, 10.0, 60.0, 0.5), x0)
        bal = energy.energy_balance(sim)
        assert abs(bal["relative_residual"]) < 1e-11
        assert (bal["Rs"] > 0) == include_Rs and bal["Ra"] > 0
    bat = model.battery_only(paper_params, "thevenin")
    t = np.linspace(0.0, 100.0, 1001)
    sim = model.simulate(bat, t, np.column_stack([np.full(t.size, VOC), np.full(t.size, 80.0)]), np.array([0.0, 0.9]))
    bal = energy.energy_balance(sim)
    assert abs(bal["relative_residual"]) < 1e-11
    # battery terminal energy = Vterm iL integrated: against a closed form of the RC pair
    b = paper_params.battery
    tau = b.Rth * b.Cth
    vrc_int = b.Rth * 80.0 * (100.0 - tau * (1 - np.exp(-100.0 / tau)))
    expected = (VOC - b.Rs * 80.0) * 80.0 * 100.0 - 80.0 * vrc_int
    assert bal["battery"] == pytest.approx(expected, rel=1e-10)
    q = energy.charge_drawn(sim)[-1]
    assert q == pytest.approx(8000.0, rel=1e-12)
    assert sim["SOC"][-1] - 0.9 == pytest.approx(-q / energy.capacity(sim), rel=1e-9)


@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
def test_nonlinear_energy_balance_by_quadrature(paper_params, formulation):
    """Trapezoid with held inputs: the residual is second order in dt, and the terms agree with the
    exact LTI integrals to the quadrature's accuracy."""
    nl = _nonlinear_unified(paper_params, formulation)
    lti = model.unified(paper_params, formulation, extended=True)
    res = {}
    for dt in (2e-3, 1e-3):
        t, u, x0 = _step(lti, paper_params, horizon=1.2, dt=dt)
        sim = model.simulate(nl, t, u, x0, rtol=1e-11, atol=1e-11)
        bal = energy.energy_balance(sim)
        exact = energy.energy_balance(model.simulate(lti, t, u, x0))
        res[dt] = abs(bal["relative_residual"])
        assert set(bal) == set(exact)
        for key in ("source", "Ra", "load", "battery", "delta_Jeq"):
            assert bal[key] == pytest.approx(exact[key], rel=1e-4), key
        q_nl, q = energy.charge_drawn(sim)[-1], energy.charge_drawn(model.simulate(lti, t, u, x0))[-1]
        assert q_nl == pytest.approx(q, rel=1e-6)
    assert res[1e-3] < 1e-5
    assert res[1e-3] < res[2e-3] / 2.5          # ~4x per halving (second order)


def test_energy_declarations_live_with_the_subsystems(paper_params):
    bat, dt = model.battery(paper_params, "paper"), model.drivetrain(paper_params)
    assert set(bat.physics.terms) == {"source", "Rth", "Rs", "battery"}
    assert set(dt.physics.terms) == {"electrical", "Ra", "friction", "load", "coupling", "mechanical"}
    sys = model.unified(paper_params, "paper")
    roles = sys.physics.balance_roles()
    # the terminals are an internal port: reported, not balanced
    assert roles["battery"] == 0 and roles["electrical"] == 0 and roles["source"] == 1 and roles["Ra"] == -1
    assert list(energy.power_forms(sys)) == ["source", "Rth", "Rs", "Ra", "friction", "load", "coupling",
                                             "battery", "mechanical"]


def test_model_holds_no_file_io():
    """model/ is equations and numerics: no file is opened, read or written there (the output layer
    studies/output/ and studies/settings.py do that)."""
    import re
    from pathlib import Path

    pattern = re.compile(r"\bopen\(|\.write_text\(|\.read_text\(|\.to_csv\(|\.savefig\(|os\.replace\(|"
                         r"tempfile|import mcap|import rerun|\bos\.umask\(|yaml\.safe_load")
    root = Path(model.__file__).resolve().parent
    offenders = [f"{f.name}:{i + 1}" for f in sorted(root.glob("*.py"))
                 for i, line in enumerate(f.read_text().splitlines()) if pattern.search(line)]
    assert offenders == []


def test_ocv_curve_battery_balances_its_energy_and_charge(paper_params):
    """A nonlinear OCV(SOC) (the open-circuit voltage falls as the pack discharges): the energy
    balance from the declarations closes to the quadrature's accuracy and SOC integrates iL."""
    ocv = lambda soc: 330.0 + 70.0 * soc - 5.0 * soc ** 2     # V; complex-step friendly
    nl = _nonlinear_unified(paper_params, "thevenin", ocv=ocv)
    t = model.time_grid(1.5, 1e-3, [0.3])
    u = np.where(t < 0.3, 10.0, 60.0)[:, None]
    x0, _ = model.equilibrium(nl, np.array([10.0]), {"SOC": 0.8})
    sim = model.simulate(nl, t, u, x0, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(sim.signal("battery.OCV"), ocv(sim["SOC"]), rtol=1e-15)
    bal = energy.energy_balance(sim)
    assert abs(bal["relative_residual"]) < 1e-5
    q = energy.charge_drawn(sim)[-1]
    assert sim["SOC"][-1] - sim["SOC"][0] == pytest.approx(-q / paper_params.battery.Qnom, rel=1e-6)
