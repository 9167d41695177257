"""Scenarios on a designed loop and their metrics: the linearised load step, the nonlinear load pulse
against the inverter's limit, and the margins across plants."""

from __future__ import annotations

import math

import control as ct
import numpy as np

from ..core.parameters import Parameters
from ..core.simulate import Simulation, simulate, time_grid
from .blocks import DUTY_RULES, ELEMENT_PLANTS, PLANTS, check_choice, with_defaults
from .design import Design, design
from .loop import Analysis, closed_loop, closes_stable, equilibrium, loop_transfer, margins

__all__ = ["linear_step", "recovery_time", "RECOVERY_BAND", "rejection_metrics", "load_pulse", "saturation_metrics",
           "margin_comparison"]


def linear_step(a: Analysis, dT: float, t_step: float, horizon: float, dt: float) -> Simulation:
    """The load step ``T_load -> T_load + dT`` at ``t_step`` on the linearised closed loop of ``a``
    (exact zero-order hold, :func:`model.simulate`), returned in absolute values (equilibrium plus
    deviation) with the closed loop's signal names; its ``system`` is the linearised closed loop
    (``meta["deviation"] = False``: :meth:`model.core.simulate.Simulation.signal` adds the operating
    point's values to a qualified signal's deviation)."""
    lin = a.linear
    t = time_grid(horizon, dt, [t_step])
    du = np.zeros((t.size, lin.ninputs))
    du[t >= t_step, list(lin.input_labels).index("T_load")] = dT
    n = lin.nstates
    states_only = ct.ss(lin.A, lin.B, np.eye(n), np.zeros((n, lin.ninputs)))   # the states, then y = C x + D u
    x = simulate(states_only, t, du, np.zeros(n)).x
    y = x @ np.asarray(lin.C).T + du @ np.asarray(lin.D).T
    return Simulation(t=t, u=du + a.u0, x=x + a.x0, y=y + a.y0, inputs=tuple(lin.input_labels),
                      states=tuple(lin.state_labels), outputs=tuple(lin.output_labels),
                      meta={"linear": True, "deviation": False}, system=lin)


def recovery_time(t: np.ndarray, wm: np.ndarray, wm_ref: float, t_event: float, band: float) -> float:
    """Time after ``t_event`` from which ``|wm - wm_ref| <= band`` holds to the end (0 if it never
    leaves the band; ``nan`` if it is outside at the end of the horizon)."""
    after = t >= t_event
    out = np.nonzero(after & (np.abs(wm - wm_ref) > band))[0]
    if out.size == 0:
        return 0.0
    if out[-1] == t.size - 1:
        return math.nan
    return float(t[out[-1] + 1] - t_event)


#: the recovery band: this share of the run's peak speed deviation
RECOVERY_BAND = 0.02


def rejection_metrics(sim: Simulation, wm_ref: float, t_step: float) -> dict:
    """Load-step rejection: ``speed_dip_rad_s`` (``wm_ref - min wm`` after the step),
    ``recovery_time_2pct_s`` (:func:`recovery_time` with the band 2 % of that dip),
    ``peak_current_A`` (max ``ia`` after the step), ``vterm_sag_V`` (``Vterm`` before the step minus
    its minimum after it; 0 on the ideal DC link), ``max_duty`` (max ``|duty|``)."""
    t = sim.t
    after = t >= t_step
    k0 = int(np.searchsorted(t, t_step)) - 1
    wm = sim["wm"]
    dip = float(wm_ref - wm[after].min())
    vt = sim["Vterm"]
    rec = recovery_time(t, wm, wm_ref, t_step, RECOVERY_BAND * abs(dip))
    return {"speed_dip_rad_s": dip, "recovered": bool(np.isfinite(rec)), "recovery_time_2pct_s": rec,
            "peak_current_A": float(sim["ia"][after].max()),
            "vterm_sag_V": float(vt[k0] - vt[after].min()),
            "max_duty": float(np.max(np.abs(sim["duty"])))}


def load_pulse(p: Parameters, d: Design, plant: str, wm_ref: float, T_before: float, T_pulse: float, t_step: float,
               t_release: float, horizon: float, dt: float, anti_windup: bool = True, rtol: float = 1e-7) -> Simulation:
    """The nonlinear closed loop (:func:`closed_loop`, the inverter's limit acting) under a load
    pulse ``T_before -> T_pulse`` at ``t_step``, back at ``t_release``, from the equilibrium at
    ``(wm_ref, T_before)``; stiff integration (:func:`model.simulate`, ``rtol``, ``atol`` 1e-6)."""
    sys = closed_loop(p, d, plant, anti_windup=anti_windup)
    x0, u0 = equilibrium(p, sys, wm_ref, T_before)
    t = time_grid(horizon, dt, [t_step, t_release])
    u = np.tile(u0, (t.size, 1))
    u[(t >= t_step) & (t < t_release), 1] = T_pulse
    return simulate(sys, t, u, x0, meta={"anti_windup": anti_windup}, rtol=rtol, atol=1e-6)


def saturation_metrics(sim: Simulation, wm_ref: float, t_step: float, t_release: float) -> dict:
    """Of a :func:`load_pulse` run: ``speed_dip_rad_s`` (during the pulse), ``overshoot_rad_s``
    (``max wm - wm_ref`` after the release), ``recovery_time_2pct_s`` (after the release, band 2 % of
    the dip), ``time_at_voltage_limit_s`` (samples with ``|duty_cmd| >= 1``, times ``dt``),
    ``max_va_over_vterm`` (max ``|Va| / Vterm``: <= 1, the limit respected), ``peak_current_A``."""
    t = sim.t
    wm = sim["wm"]
    during = (t >= t_step) & (t < t_release)
    after = t >= t_release
    dip = float(wm_ref - wm[during].min())
    dt = np.diff(t, append=t[-1])
    rec = recovery_time(t, wm, wm_ref, t_release, RECOVERY_BAND * abs(dip))
    return {"speed_dip_rad_s": dip, "overshoot_rad_s": float(max(wm[after].max() - wm_ref, 0.0)),
            "recovered": bool(np.isfinite(rec)), "recovery_time_2pct_s": rec,
            "time_at_voltage_limit_s": float(np.sum(dt[np.abs(sim["duty_cmd"]) >= 1.0])),
            "max_va_over_vterm": float(np.max(np.abs(sim["Va"]) / sim["Vterm"])),
            "peak_current_A": float(sim["ia"].max())}


def margin_comparison(p: Parameters, s: dict | None = None, kind: str = "pi", plants: tuple = PLANTS) -> dict:
    """The margins (:func:`margins`) of a ``kind`` controller designed on the drivetrain-only model,
    evaluated on each of ``plants`` (default the drivetrain-only and the unified model;
    :data:`ELEMENT_PLANTS` adds the drivetrain with ``Rs`` only), per duty rule, at the settings'
    operating point: ``{(rule, plant): margins}`` plus ``{("stable", rule, plant): bool}``."""
    for plant in plants:
        check_choice("plant", plant, ELEMENT_PLANTS)
    s = with_defaults(s)
    w0, T0 = s["wm_ref_rad_s"], s["T_load_Nm"]
    out = {}
    for rule in DUTY_RULES:
        d = design(kind, p, "drivetrain_only", rule, w0, T0, s["formulation"], s)
        for plant in plants:
            A, b, c, dd = L = loop_transfer(p, d, plant, w0, T0)
            out[(rule, plant)] = margins(L)
            # closing the loop at the cut gives the closed-loop poles L can see (all but SOC and, on the ideal
            # DC link, the undriven sensor filter; tests/test_control.py): stable when all are in the left half-plane
            out[("stable", rule, plant)] = closes_stable(L)
    return out
