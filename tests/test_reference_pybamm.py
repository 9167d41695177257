"""Independent reference: the battery-only model against PyBaMM's Thevenin equivalent circuit.

``model.battery_only(p, formulation)`` (states ``[Vc, SOC]``, inputs ``[Voc, iL]``, ``iL`` positive
discharging) is simulated exactly (zero-order hold) with ``model.core.simulate`` and compared with
``pybamm.equivalent_circuit.Thevenin()`` (one RC pair), solved by IDAKLU at rtol = atol = 1e-10,
for a piecewise-constant current that rests, discharges, rests, charges and rests.

Conventions (PyBaMM 26.10, see NOTES.md): discharge current is positive, as for ``iL``;
``Voltage = OCV - I*R0 + eta1`` with ``eta1 = "Element-1 overpotential [V]" = -V_rc``.
The project's two formulations map to PyBaMM as
    "thevenin":  Vc = V_rc = -eta1
    "paper":     Vc = Voc - V_rc        (exact for constant Voc, as here)
and both give ``Vterm = Voltage`` and ``SOC = SoC``.

PyBaMM's "Maximum SoC" event trips at t = 0 for ``Initial SoC = 1.0``; it is dropped (after
checking that it exists), so both models start from the paper's SOC0 = 1.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

os.environ.setdefault("PYBAMM_DISABLE_TELEMETRY", "true")

import numpy as np
import pytest

pybamm = pytest.importorskip("pybamm")  # a guard only: the test extra installs pybamm

ROOT = Path(__file__).resolve().parents[1]
try:
    import model
except ImportError:  # running plain `pytest` without an installed project
    sys.path.insert(0, str(ROOT))
    import model
from studies.settings import load_parameters

CONFIG = ROOT / "config" / "paper.yaml"

#: (duration [s], current [A], positive discharging): rest, discharge, rest, charge, rest.
PROFILE = ((100.0, 0.0), (600.0, 100.0), (300.0, 0.0), (600.0, -50.0), (300.0, 0.0))
#: PyBaMM output period; 7 s does not divide the segment lengths, so every segment has interior
#: points and a shorter last step (a non-uniform grid for the exact simulation too).
PERIOD_S = 7
V_TOL = 1e-6     # V
SOC_TOL = 1e-9   # -


def _step_string(duration: float, current: float) -> str:
    d = f"{duration:g} seconds"
    if current == 0:
        return f"Rest for {d}"
    verb = "Discharge" if current > 0 else "Charge"
    return f"{verb} at {abs(current):g} A for {d}"


@pytest.fixture(scope="module")
def p():
    return load_parameters(CONFIG)


@pytest.fixture(scope="module")
def reference(p):
    """PyBaMM's solution at its output times, with the segment index of each sample."""
    b, s = p.battery, p.initial_state
    ecm = pybamm.equivalent_circuit.Thevenin()  # one RC pair by default
    names = [e.name for e in ecm.events]
    assert "Maximum SoC" in names, f"PyBaMM's events changed: {names}"
    ecm.events = [e for e in ecm.events if e.name != "Maximum SoC"]
    pv = ecm.default_parameter_values
    pv.update({
        "Open-circuit voltage [V]": b.Voc,          # constant OCV: a plain float
        "R0 [Ohm]": b.Rs,
        "R1 [Ohm]": b.Rth,
        "C1 [F]": b.Cth,
        "Entropic change [V/K]": 0.0,
        "Cell capacity [A.h]": b.Qnom_Ah,
        "Nominal cell capacity [A.h]": b.Qnom_Ah,
        "Initial SoC": s.SOC,
        "Element-1 initial overpotential [V]": -(b.Voc - s.Vc),  # paper Vc0 = Voc: at rest
        "Upper voltage cut-off [V]": 10.0 * b.Voc,
        "Lower voltage cut-off [V]": -10.0 * b.Voc,
    })
    experiment = pybamm.Experiment([_step_string(d, i) for d, i in PROFILE], period=f"{PERIOD_S} seconds")
    solver = pybamm.IDAKLUSolver(rtol=1e-10, atol=1e-10)
    sol = pybamm.Simulation(ecm, parameter_values=pv, experiment=experiment, solver=solver).solve()
    assert len(sol.sub_solutions) == len(PROFILE)
    seg = np.concatenate([np.full(ss.t.size, j) for j, ss in enumerate(sol.sub_solutions)])
    out = {name: np.asarray(sol[var].entries, float) for name, var in (
        ("t", "Time [s]"), ("I", "Current [A]"), ("V", "Voltage [V]"), ("OCV", "Open-circuit voltage [V]"),
        ("eta1", "Element-1 overpotential [V]"), ("SoC", "SoC"))}
    assert out["t"].size == seg.size
    out["segment"] = seg
    return out


def _switch_times() -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum([d for d, _ in PROFILE])])


def _snap(t_pb: np.ndarray) -> np.ndarray:
    """PyBaMM's times on a clean grid: twins at a switch (100 and 100.00000000000001) merged,
    switch times exact."""
    edges = _switch_times()
    t = np.array(t_pb, float)
    for e in edges:
        t[np.abs(t - e) < 1e-9 * max(1.0, e)] = e
    return t


@pytest.fixture(scope="module")
def simulations(p, reference):
    """Exact ZOH simulation of battery_only on the union of PyBaMM's sample times."""
    t_ref = _snap(reference["t"])
    grid = np.unique(t_ref)
    edges = _switch_times()
    assert np.all(np.isin(edges, grid)), "every current switch must be a grid point"
    # u[k] is held on [grid[k], grid[k+1]): the current of the segment that interval lies in
    k_seg = np.clip(np.searchsorted(edges, grid, side="right") - 1, 0, len(PROFILE) - 1)
    currents = np.array([i for _, i in PROFILE])
    u = np.column_stack([np.full(grid.size, p.battery.Voc), currents[k_seg]])
    out = {}
    for formulation in model.FORMULATIONS:
        sys_ = model.battery_only(p, formulation)
        vc0 = p.initial_state.Vc if formulation == "paper" else p.battery.Voc - p.initial_state.Vc
        sim = model.simulate(sys_, grid, u, np.array([vc0, p.initial_state.SOC]))
        # at each PyBaMM sample: the state at that time and the output with that sample's current
        # (the last sample of a segment is the left limit, before the switch)
        idx = np.searchsorted(grid, t_ref)
        assert np.array_equal(grid[idx], t_ref)
        x = sim.x[idx]
        u_s = np.column_stack([np.full(idx.size, p.battery.Voc), currents[reference["segment"]]])
        C, D = np.asarray(sys_.C, float), np.asarray(sys_.D, float)
        y = x @ C.T + u_s @ D.T
        out[formulation] = {"sim": sim, "idx": idx, "y": y, "outputs": list(sys_.output_labels)}
    return out


def test_pybamm_profile_and_sign_conventions(p, reference):
    """The reference itself: the intended current, discharge positive, eta1 = -V_rc, V = OCV - I R0 + eta1."""
    edges = _switch_times()
    seg, t, I = reference["segment"], reference["t"], reference["I"]
    for j, (_, i) in enumerate(PROFILE):
        sel = seg == j
        assert np.all((t[sel] >= edges[j] - 1e-9) & (t[sel] <= edges[j + 1] + 1e-9))
        assert np.sum(sel) >= 10, "each segment needs interior samples"
        np.testing.assert_allclose(I[sel], i, rtol=0, atol=1e-12)
    np.testing.assert_allclose(reference["OCV"], p.battery.Voc, rtol=0, atol=1e-12)
    np.testing.assert_allclose(reference["V"], reference["OCV"] - I * p.battery.Rs + reference["eta1"],
                               rtol=0, atol=1e-9)
    end_discharge = (seg == 1) & (t == t[seg == 1].max())
    assert reference["eta1"][end_discharge][0] < -1.0        # V_rc > 0 after discharging
    assert reference["SoC"][end_discharge][0] < p.initial_state.SOC


def test_pybamm_matches_closed_form(p, reference):
    """The reference against the exact solution of the RC pair: the reference is worth trusting."""
    b = p.battery
    tau, t, seg = b.Rth * b.Cth, reference["t"], reference["segment"]
    edges = _switch_times()
    vrc = np.empty_like(t)
    soc = np.empty_like(t)
    v0, q0 = b.Voc - p.initial_state.Vc, 0.0
    for j, (d, i) in enumerate(PROFILE):
        sel = seg == j
        s = t[sel] - edges[j]
        vrc[sel] = b.Rth * i + (v0 - b.Rth * i) * np.exp(-s / tau)
        soc[sel] = p.initial_state.SOC - (q0 + i * s) / (3600.0 * b.Qnom_Ah)
        v0, q0 = b.Rth * i + (v0 - b.Rth * i) * np.exp(-d / tau), q0 + i * d
    assert np.max(np.abs(-reference["eta1"] - vrc)) < 1e-8
    assert np.max(np.abs(reference["SoC"] - soc)) < 1e-12


@pytest.mark.parametrize("formulation", model.FORMULATIONS)
def test_battery_only_matches_pybamm(p, reference, simulations, formulation):
    r = simulations[formulation]
    y = dict(zip(r["outputs"], r["y"].T))
    voc = p.battery.Voc
    v_rc = y["Vc"] if formulation == "thevenin" else voc - y["Vc"]
    err_v = np.max(np.abs(y["Vterm"] - reference["V"]))
    err_rc = np.max(np.abs(v_rc - (-reference["eta1"])))
    err_soc = np.max(np.abs(y["SOC"] - reference["SoC"]))
    assert err_v < V_TOL, f"{formulation}: terminal voltage off by {err_v:.3g} V"
    assert err_rc < V_TOL, f"{formulation}: RC voltage off by {err_rc:.3g} V"
    assert err_soc < SOC_TOL, f"{formulation}: SOC off by {err_soc:.3g}"
    # the comparison is not vacuous: the signals move by far more than the tolerance
    assert np.ptp(reference["V"]) > 5.0 and np.ptp(reference["eta1"]) > 1.0
    assert np.ptp(reference["SoC"]) > 0.1


@pytest.mark.parametrize("formulation", model.FORMULATIONS)
def test_simulation_outputs_are_the_sampled_outputs(reference, simulations, formulation):
    """``sim.y`` (u held on [t_k, t_k+1)) equals the reference-side output at every sample that
    is not the left limit at the end of a segment."""
    r = simulations[formulation]
    sim, idx, seg = r["sim"], r["idx"], reference["segment"]
    t = sim.t[idx]
    ends = _switch_times()[1:][seg]
    start_of_next = t < ends
    assert start_of_next.sum() > 0.8 * t.size
    np.testing.assert_allclose(sim.y[idx][start_of_next], r["y"][start_of_next], rtol=0, atol=1e-9)


def test_formulations_agree_for_constant_voc(p, simulations):
    """For constant Voc the two formulations are one circuit: Vc_paper = Voc - V_rc."""
    a, b = simulations["paper"], simulations["thevenin"]
    ya, yb = dict(zip(a["outputs"], a["y"].T)), dict(zip(b["outputs"], b["y"].T))
    np.testing.assert_allclose(ya["Vc"], p.battery.Voc - yb["Vc"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(ya["Vterm"], yb["Vterm"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(ya["SOC"], yb["SOC"], rtol=0, atol=1e-13)
