"""A vehicle on a drive cycle: the closed loop of :mod:`model.vehicle.plant` through :func:`model.simulate`, and its metrics.

:func:`setup` turns a vehicle file's contents (``config/vehicles/*.yaml``, read by the caller) and a
cell OCV curve into the parameter set, the pack OCV curve, the driver's limits and the closed
loop.  :func:`run` simulates a speed trace: the input ``a_ref`` is the slope of each sample
interval (the reference is the trace linear between samples, the integration broken at every
sample, :func:`model.vehicle.plant.cycle_inputs`), output on a grid ``dt_out`` (default 0.1 s) inside
the intervals.  :func:`metrics` computes the table row; :func:`energy_balance` the balance of
the whole loop from the sampled signals (trapezoid rule).

Solver: Radau (the loop is stiff: current loop ~500 rad/s against the ~0.1 rad/s road load), with
:data:`RTOL` = 1e-3 and the per-state absolute tolerances :data:`ATOL` (V, 1, A, rad/s, m/s,
N m, V).  ``benchmarks/drive_cycle.py`` compares that run with one at 1e-7 (SOC, energies and
tracking error agree to the digits the table prints); ``tests/test_drive_cycle.py`` checks it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core.ocv import OCVCurve
from ..core.parameters import Parameters
from .plant import CycleGrade, DriverLimits, closed_loop, cycle_inputs
from ..core.simulate import Simulation, simulate
from .road import Vehicle

__all__ = ["Setup", "setup", "plant_parts", "graded_system", "cells_in_series", "run", "metrics", "energy_balance", "RTOL", "ATOL", "DT_OUT"]

RTOL = 1e-3
#: absolute tolerances per state ``[Vc, SOC, ia, wm, v_ref, xi_w, xi_i]`` at :data:`RTOL`
ATOL = (1e-2, 1e-6, 1e-1, 1e-1, 1e-3, 1e-1, 1e-2)
DT_OUT = 0.1


def cells_in_series(V_nominal: float, cell: OCVCurve) -> int:
    """``round(V_nominal / mean cell OCV over SOC in [0, 1])``: the cell's energy-average voltage."""
    mean = float(np.mean(cell(np.linspace(0.0, 1.0, 2001))))
    return int(round(V_nominal / mean))


@dataclass(frozen=True)
class Setup:
    name: str
    p: Parameters
    vehicle: Vehicle
    ocv: OCVCurve
    limits: DriverLimits
    soc0: float
    P_aux: float
    system: Any
    formulation: str = "thevenin"


def plant_parts(name: str, doc: dict, cell: OCVCurve, base: Parameters | None = None):
    """``(p, vehicle, pack ocv, limits)`` for the vehicle file ``doc``, as :func:`setup` uses them
    (no closed loop built: :mod:`model.vehicle.linear_validity` composes its own plant from the same parts)."""
    veh = Vehicle.from_mapping(doc["vehicle"])
    pack, m = doc["pack"], doc["motor"]
    V = float(pack["V_nominal"])
    ocv = OCVCurve(cell.soc, cell.volts, cells_in_series(V, cell), name=f"{name} pack")
    base = base or Parameters.paper()
    p = base.replace(Voc=V, Qnom_Ah=float(pack["energy_capacity"]) / V / 3600.0, Kt=m["Kt"], Kv=m["Kv"], Ra=m["Ra"],
                     La=m["La"], Beq=0.0)
    I = float(pack["P_out_max"]) / V
    lim = DriverLimits(T_max=float(m["rating"]["T_max"]), P_max=float(m["rating"]["P_max"]), I_discharge=I, I_charge=I)
    return p, veh, ocv, lim


def setup(name: str, doc: dict, cell: OCVCurve, base: Parameters | None = None, formulation: str = "thevenin") -> Setup:
    """The closed loop for the vehicle file ``doc`` (its ``vehicle``, ``pack`` and ``motor`` sections).

    Battery: ``base``'s (default the paper's) ``Rs``, ``Rth``, ``Cth``; ``Qnom = energy_capacity /
    V_nominal``; OCV ``cells_in_series(V_nominal) x cell``.  Motor: the file's DC-equivalent
    ``Kt = Kv``, ``Ra``, ``La``; ``Beq = 0`` (the road load carries the vehicle's losses).  Limits:
    ``T_max``, ``P_max`` of the motor rating; battery discharge and charge current
    ``P_out_max / V_nominal`` (FASTSim's pack has one power limit both ways).  SOC starts at the
    pack's ``max_soc`` (FASTSim's start).
    """
    p, veh, ocv, lim = plant_parts(name, doc, cell, base)
    pack = doc["pack"]
    return Setup(name, p, veh, ocv, lim, float(pack["max_soc"]), float(pack.get("P_aux", 0.0)),
                 closed_loop(p, veh, ocv, lim, formulation), formulation)


def graded_system(s: Setup, t_cycle, grade_cycle):
    """``s``'s closed loop on a road whose grade [1] is ``grade_cycle`` at the samples ``t_cycle``
    [s], linear between them like the speed (:class:`model.vehicle.plant.CycleGrade`)."""
    return closed_loop(s.p, s.vehicle, s.ocv, s.limits, s.formulation, grade=CycleGrade(t_cycle, grade_cycle))


def run(s: Setup, t_cycle, v_cycle, dt_out: float | None = DT_OUT, rtol: float = RTOL, atol=ATOL,
        grade=None, x0=None) -> Simulation:
    """The closed loop on the speed trace ``(t_cycle, v_cycle)`` [s, m/s] from rest at ``s.soc0``.

    ``grade``: ``None`` (the vehicle's constant grade: ``s.system``) or the road grade [1] at the
    samples (:func:`graded_system`; the simulation then has an output ``grade``).  ``x0``: another
    start state (:data:`model.vehicle.plant.CLOSED_LOOP_STATES`)."""
    t, u = cycle_inputs(t_cycle, v_cycle, dt_out)
    if x0 is None:
        x0 = np.zeros(7)
        x0[1] = s.soc0
        x0[4] = float(v_cycle[0])
        x0[3] = float(s.vehicle.motor_speed(v_cycle[0]))
    system = s.system if grade is None else graded_system(s, t_cycle, grade)
    return simulate(system, t, u, x0, meta={"vehicle": s.name}, rtol=rtol, atol=np.asarray(atol, float))


def _trapz(y, t):
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def _pos(y):
    return np.maximum(y, 0.0)


def energy_balance(s: Setup, sim: Simulation) -> dict[str, float]:
    """The loop's energy balance [J] over the run: ``source = losses + road + brakes + d(stores)``.

    ``source`` = integral ``OCV iL`` (the battery's chemical energy); losses ``Rs iL^2``,
    ``Vc^2 / Rth`` (thevenin), ``Ra ia^2``; ``road`` = integral ``T_road wm``; ``brakes`` = integral
    ``T_brake wm``; stores ``Cth Vc^2/2``, ``La ia^2/2``, ``J wm^2/2`` (end minus start).
    ``residual`` = source minus the rest; trapezoid rule on the output grid."""
    t = sim.t
    b, d = s.p.battery, s.p.drivetrain
    J = float(s.vehicle.Jeq)
    iL, Vc, ia, wm = sim["iL"], sim["Vc"], sim["ia"], sim["wm"]
    out = {"source": _trapz(sim["OCV"] * iL, t), "Rs": _trapz(b.Rs * iL ** 2, t), "Rth": _trapz(Vc ** 2 / b.Rth, t),
           "Ra": _trapz(d.Ra * ia ** 2, t), "road": _trapz(sim["T_road"] * wm, t),
           "brakes": _trapz(sim["T_brake"] * wm, t)}
    store = lambda k: 0.5 * b.Cth * Vc[k] ** 2 + 0.5 * d.La * ia[k] ** 2 + 0.5 * J * wm[k] ** 2
    out["stored"] = float(store(-1) - store(0))
    out["residual"] = out["source"] - sum(out[k] for k in ("Rs", "Rth", "Ra", "road", "brakes", "stored"))
    return out


def metrics(s: Setup, sim: Simulation) -> dict[str, float]:
    """One row of ``tables/drive_cycles.csv`` (units in the keys)."""
    t = sim.t
    veh = s.vehicle
    v = veh.vehicle_speed(sim["wm"])
    err = v - sim["v_ref"]
    P_b = sim["Vterm"] * sim["iL"]
    dist = _trapz(v, t)
    km = dist / 1000.0
    J = float(veh.Jeq)
    # wheel (tractive) power, FASTSim's definition on the simulated motion: (m + n Jw/r^2) a v + F(v) v
    a = veh.vehicle_speed((sim["Te"] - sim["T_road"] - sim["T_brake"]) / J)
    grade = sim["grade"] if "grade" in sim.outputs else None        # a graded run: the grade it drove on
    P_w = veh.equivalent_mass * a * v + np.asarray(veh.road_load_force(v, grade), float) * v
    E_w_pos, E_w_neg = _trapz(_pos(P_w), t), -_trapz(_pos(-P_w), t)
    E_out, E_in = _trapz(_pos(P_b), t), _trapz(_pos(-P_b), t)
    E_brake = _trapz(sim["T_brake"] * sim["wm"], t)
    bal = energy_balance(s, sim)
    return {
        "duration_s": float(t[-1] - t[0]), "distance_m": dist,
        "speed_error_rms_m_s": float(np.sqrt(_trapz(err ** 2, t) / (t[-1] - t[0]))),
        "speed_error_max_m_s": float(np.max(np.abs(err))),
        "battery_current_max_A": float(np.max(sim["iL"])), "battery_current_min_A": float(np.min(sim["iL"])),
        "battery_power_max_W": float(np.max(P_b)), "battery_power_min_W": float(np.min(P_b)),
        "motor_current_max_A": float(np.max(np.abs(sim["ia"]))),
        "vterm_min_V": float(np.min(sim["Vterm"])), "vterm_max_V": float(np.max(sim["Vterm"])),
        "soc_start": float(sim["SOC"][0]), "soc_end": float(sim["SOC"][-1]),
        "wheel_energy_positive_J": E_w_pos, "wheel_energy_negative_J": E_w_neg,
        "wheel_energy_per_km_Wh_km": E_w_pos / 3600.0 / km,
        "battery_energy_out_J": E_out, "battery_energy_in_J": E_in,
        "battery_energy_net_J": E_out - E_in, "battery_energy_per_km_Wh_km": (E_out - E_in) / 3600.0 / km,
        "regenerated_energy_J": E_in,
        "regen_share_of_braking": E_in / -E_w_neg if E_w_neg < 0 else float("nan"),
        "friction_brake_energy_J": E_brake,
        "time_at_limit_s": _trapz(sim["at_limit"], t),
        "motor_copper_loss_J": bal["Ra"], "battery_loss_J": bal["Rs"] + bal["Rth"],
        "energy_balance_residual_rel": bal["residual"] / bal["source"] if bal["source"] else float("nan"),
        "solver_nfev": int(sim.meta.get("nfev", 0)),
    }
