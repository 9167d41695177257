"""Tests of model.analysis.energy: the energy balance closes for both formulations, each power is the product
of the signals it names, exact energies agree with quadrature of the sampled powers, and the
Kt != Kv coupling term is what an independent integral says it is.
"""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
import scipy.integrate

import model
from model.analysis import energy

VOC = 400.0
SINKS = ("Rth", "Rs", "Ra", "friction", "load", "coupling")


def _sim(p, formulation, scenario, dt=1e-3, horizon=2.0, t_step=0.5, T=50.0):
    sys = model.unified(p, formulation, extended=True)
    t = model.time_grid(horizon, dt, [t_step])
    if scenario == "startup":     # the paper's initial state: at rest, Vc = Voc, T_load = 0 then a step
        x0 = model.initial_state_vector(p, formulation)
        u = model.step_inputs(t, VOC, 0.0, T, t_step)
    elif scenario == "load_step":  # from the unloaded equilibrium
        x0, _ = model.equilibrium(sys, np.array([VOC, 0.0]), {"SOC": 1.0})
        u = model.step_inputs(t, VOC, 0.0, T, t_step)
    elif scenario == "voc_step":
        x0, _ = model.equilibrium(sys, np.array([VOC, T]), {"SOC": 1.0})
        u = np.column_stack([np.where(t < t_step, VOC, VOC - 20.0), np.full(t.size, T)])
    else:
        raise AssertionError(scenario)
    return model.simulate(sys, t, u, x0)


# ------------------------------------------------------------------------------ balance
@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
@pytest.mark.parametrize("scenario,T", [("load_step", 50.0), ("load_step", -50.0), ("startup", 50.0),
                                        ("voc_step", 50.0)])
def test_energy_balance_closes(paper_params, formulation, scenario, T):
    sim = _sim(paper_params, formulation, scenario, T=T)
    bal = energy.energy_balance(sim, paper_params, formulation)
    assert abs(bal["relative_residual"]) < 1e-9
    lhs = bal["source"]
    rhs = sum(bal[k] for k in SINKS) + sum(bal[f"delta_{s}"] for s in energy.STORES)
    assert lhs - rhs == pytest.approx(bal["residual"], abs=1e-9 * abs(lhs))
    assert bal["coupling"] == 0.0  # Kt = Kv: a lossless machine
    for k in ("Rth", "Rs", "Ra", "friction"):
        assert bal[k] > 0  # dissipation


@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
def test_a_wrong_matrix_breaks_the_balance(paper_params, formulation, monkeypatch):
    """The balance is a check of A and B: perturb one entry and it no longer closes."""
    real = energy.unified_matrices

    def broken(p, f="paper"):
        A, B = real(p, f)
        A = A.copy()
        A[1, 2] *= 1.01  # back-EMF 1 % off in the KVL row only
        return A, B

    sys = model.unified(paper_params, formulation, extended=True)
    t = model.time_grid(2.0, 1e-3, [0.5])
    x0 = model.initial_state_vector(paper_params, formulation)
    u = model.step_inputs(t, VOC, 0.0, 50.0, 0.5)
    A, B = broken(paper_params, formulation)
    bad = ct.ss(A, B, np.asarray(sys.C), np.asarray(sys.D), states=list(sys.state_labels),
                inputs=list(sys.input_labels), outputs=list(sys.output_labels))
    monkeypatch.setattr(energy, "unified_matrices", broken)
    bal = energy.energy_balance(model.simulate(bad, t, u, x0), paper_params, formulation)
    assert abs(bal["relative_residual"]) > 1e-4


def test_battery_and_drivetrain_sub_balances(paper_params):
    """Across the terminals: E_source = E_Rth + E_Rs + E_battery + dE_Cth (battery side) and
    E_battery = E_Ra + E_friction + E_load + E_coupling + dE_La + dE_Jeq (drivetrain side)."""
    for f in model.FORMULATIONS:
        bal = energy.energy_balance(_sim(paper_params, f, "startup"), paper_params, f)
        scale = abs(bal["source"])
        assert bal["source"] - bal["Rth"] - bal["Rs"] - bal["delta_Cth"] == pytest.approx(bal["battery"], abs=1e-9 * scale)
        drive = bal["Ra"] + bal["friction"] + bal["load"] + bal["coupling"] + bal["delta_La"] + bal["delta_Jeq"]
        assert drive == pytest.approx(bal["battery"], abs=1e-9 * scale)
        assert bal["mechanical"] == pytest.approx(bal["friction"] + bal["load"] + bal["delta_Jeq"], abs=1e-9 * scale)


def test_terminal_quantities_agree_between_formulations(paper_params):
    """The two formulations are the same battery seen from its terminals for constant Voc."""
    b = {f: energy.energy_balance(_sim(paper_params, f, "startup"), paper_params, f) for f in model.FORMULATIONS}
    for k in ("battery", "mechanical", "Rs", "Ra", "friction", "load", "delta_La", "delta_Jeq"):
        assert b["thevenin"][k] == pytest.approx(b["paper"][k], rel=1e-8), k


@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
def test_steady_state_energies_by_hand(paper_params, formulation):
    """At the loaded equilibrium every power is constant: E = P * horizon with P from the DC circuit."""
    p, T, horizon = paper_params, 50.0, 10.0
    b, d = p.battery, p.drivetrain
    Rt = d.Ra + b.Rs + b.Rth
    wm = (d.Kt * VOC - Rt * T) / (d.Kt * d.Kv + Rt * d.Beq)
    ia = (d.Beq * wm + T) / d.Kt
    sys = model.unified(p, formulation, extended=True)
    x0, _ = model.equilibrium(sys, np.array([VOC, T]), {"SOC": 1.0})
    t = model.time_grid(horizon, 0.05)
    sim = model.simulate(sys, t, np.tile([VOC, T], (t.size, 1)), x0)
    bal = energy.energy_balance(sim, p, formulation)
    expected = {"source": VOC * ia, "Rth": b.Rth * ia ** 2, "Rs": b.Rs * ia ** 2, "Ra": d.Ra * ia ** 2,
                "friction": d.Beq * wm ** 2, "load": T * wm, "battery": (VOC - (b.Rs + b.Rth) * ia) * ia,
                "mechanical": d.Kt * ia * wm}
    for k, P in expected.items():
        assert bal[k] == pytest.approx(P * horizon, rel=1e-10), k
    for s in energy.STORES:
        assert abs(bal[f"delta_{s}"]) < 1e-9 * bal["source"]


@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
def test_exact_energies_survive_the_soc_horizon_step(paper_config, paper_params, formulation):
    """The SOC study's own grid (soc_horizon_s, soc_dt_s = 1 s) at the loaded equilibrium."""
    cfg = paper_config["studies"]["step_load"]
    horizon, dt, T = cfg["soc_horizon_s"], cfg["soc_dt_s"], cfg["T_load_step_Nm"]
    sys = model.unified(paper_params, formulation, extended=True)
    x0, _ = model.equilibrium(sys, np.array([VOC, T]), {"SOC": 1.0})
    t = model.time_grid(horizon, dt)
    sim = model.simulate(sys, t, np.tile([VOC, T], (t.size, 1)), x0)
    bal = energy.energy_balance(sim, paper_params, formulation)
    assert bal["source"] == pytest.approx(VOC * x0[1] * horizon, rel=1e-9)
    assert abs(bal["relative_residual"]) < 1e-9


# ------------------------------------------------------------------- Kt != Kv coupling
@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
@pytest.mark.parametrize("scenario", ["load_step", "startup"])
def test_coupling_term_with_kt_not_kv(paper_params, formulation, scenario):
    p = paper_params.replace(Kt=1.0, Kv=0.9)
    sim = _sim(p, formulation, scenario, dt=1e-4, horizon=1.5)
    bal = energy.energy_balance(sim, p, formulation)
    assert abs(bal["relative_residual"]) < 1e-9  # the balance still closes with the coupling term
    # independent: trapezoid of (Kv - Kt) ia wm on the fine grid
    ref = scipy.integrate.trapezoid((0.9 - 1.0) * sim["ia"] * sim["wm"], sim.t)
    assert ref != 0
    assert bal["coupling"] == pytest.approx(ref, rel=1e-5)
    # without it the books do not close: the machine creates/destroys energy at (Kv - Kt) ia wm
    assert abs(bal["residual"] + bal["coupling"]) > 1e3 * abs(bal["residual"])


# ----------------------------------------------------------------- instantaneous powers
@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
def test_powers_are_products_of_the_signals(paper_params, formulation):
    p = paper_params
    b, d = p.battery, p.drivetrain
    sim = _sim(p, formulation, "voc_step")
    P = energy.powers(sim, p, formulation)
    ia, wm, vc, voc, tl = sim["ia"], sim["wm"], sim["Vc"], sim["Voc"], sim["T_load"]
    scale = lambda x: 1e-12 * max(np.abs(x).max(), 1.0)
    checks = {
        "P_battery_W": sim["Vterm"] * ia,          # from the extended model's Vterm output
        "P_mechanical_W": sim["Te"] * wm,
        "P_Rs_W": b.Rs * ia ** 2, "P_Ra_W": d.Ra * ia ** 2, "P_friction_W": d.Beq * wm ** 2,
        "P_load_W": tl * wm, "P_coupling_W": np.zeros_like(ia),
        "E_Cth_J": b.Cth * vc ** 2 / 2, "E_La_J": d.La * ia ** 2 / 2, "E_Jeq_J": d.Jeq * wm ** 2 / 2,
    }
    if formulation == "paper":
        checks["P_source_W"] = voc * (voc - vc) / b.Rth
        checks["P_Rth_W"] = (voc - vc) ** 2 / b.Rth
    else:
        checks["P_source_W"] = voc * ia
        checks["P_Rth_W"] = vc ** 2 / b.Rth
    np.testing.assert_array_equal(P["t_s"], sim.t)
    for col, ref in checks.items():
        np.testing.assert_allclose(P[col], ref, rtol=1e-12, atol=scale(ref), err_msg=col)


@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
def test_exact_energies_and_trapezoid_of_powers_converge(paper_params, formulation):
    """Trapezoid error ~ h^2: halving the step quarters it, and on a fine grid it is tiny."""
    errs = []
    for dt in (2e-3, 1e-3, 5e-4):
        sim = _sim(paper_params, formulation, "load_step", dt=dt, horizon=1.5)
        E = energy.energies(sim, paper_params, formulation)
        P = energy.powers(sim, paper_params, formulation)
        err = {}
        for name in ("source", "Rth", "Rs", "Ra", "friction", "load", "battery", "mechanical"):
            quad = scipy.integrate.cumulative_trapezoid(P[f"P_{name}_W"], sim.t, initial=0.0)
            exact = E[f"E_{name}_J"].to_numpy()
            assert exact[0] == 0.0
            err[name] = abs(quad[-1] - exact[-1]) / abs(exact[-1])
        # T_load is held on [t_k, t_k+1) and jumps at the step sample, so the load power needs the
        # held input at both ends of an interval: T_k (wm_k + wm_k+1)/2 h
        h, tl, wm = np.diff(sim.t), sim["T_load"], sim["wm"]
        quad_load = np.sum(tl[:-1] * (wm[:-1] + wm[1:]) / 2 * h)
        err["load_held"] = abs(quad_load - E["E_load_J"].iloc[-1]) / abs(E["E_load_J"].iloc[-1])
        errs.append(err)
    # the naive trapezoid of P_load is only first order, from the jump (error ~ h T wm / 2)
    assert 1.8 < errs[0]["load"] / errs[1]["load"] < 2.2
    assert 1.8 < errs[1]["load"] / errs[2]["load"] < 2.2
    for e in errs:
        del e["load"]
    for name in errs[0]:
        assert errs[-1][name] < 1e-5, name
        if errs[0][name] > 1e-8:  # above rounding: second-order convergence
            assert 3.0 < errs[0][name] / errs[1][name] < 5.0, name
            assert 3.0 < errs[1][name] / errs[2][name] < 5.0, name


def test_energies_are_cumulative_and_exact_on_a_coarse_grid(paper_params):
    """The exact (Van Loan) energies do not depend on the sampling: a coarse and a fine grid agree
    at their common points to rounding, which no quadrature would."""
    fine = _sim(paper_params, "paper", "load_step", dt=1e-4, horizon=1.0)
    coarse = _sim(paper_params, "paper", "load_step", dt=5e-2, horizon=1.0)
    Ef = energy.energies(fine, paper_params, "paper")
    Ec = energy.energies(coarse, paper_params, "paper")
    idx = np.searchsorted(fine.t, coarse.t - 1e-12)
    for name in ("source", "Ra", "load"):
        f, c = Ef[f"E_{name}_J"].to_numpy()[idx], Ec[f"E_{name}_J"].to_numpy()
        np.testing.assert_allclose(c, f, rtol=1e-9, atol=1e-9 * abs(f[-1]))
    assert np.all(np.diff(Ef["E_Ra_J"]) >= 0)


# ------------------------------------------------------------------------- contracts
def test_energy_functions_reject_other_models_and_formulations(paper_params):
    sys = model.drivetrain_only(paper_params)
    t = np.linspace(0, 0.1, 11)
    sim = model.simulate(sys, t, np.tile([VOC, 0.0], (11, 1)), np.zeros(2))
    for fn in (energy.powers, energy.energies, energy.energy_balance):
        with pytest.raises(ValueError):
            fn(sim, paper_params, "paper")
    with pytest.raises(ValueError, match="formulation"):
        energy.power_forms(paper_params, "norton")


def test_power_forms_are_symmetric(paper_params):
    for f in model.FORMULATIONS:
        for name, Q in {**energy.power_forms(paper_params, f), **energy.storage_forms(paper_params)}.items():
            assert Q.shape == (6, 6)
            np.testing.assert_array_equal(Q, Q.T, err_msg=name)
