"""Transient metrics of a load step, measured on a simulated trajectory.

Definitions (all measured on the sampled, exact trajectory; ``k0`` is the last sample before the
step at ``t_step``; "final" is the last sample of the *horizon*, not the new steady state: with the
electrochemical mode (``Rth Cth`` = 200 s at the paper's parameters) still moving, the end-of-horizon
values differ from the equilibrium ones, which are given separately):

- ``initial_current_A``  ia just before the step;  ``final_current_A``  ia at the horizon end;
- ``peak_current_A``     the extreme of ia after the step in the direction of the change
  (max for an increase, min for a decrease);
- ``overshoot_pct``      ``100 * (peak - final) / (final - initial)``, >= 0 (0: no overshoot);
- ``settling_time_2pct_s`` measured on the armature current ``ia``: the time after the step from
  which ia stays within 2 % of ``|final - initial|`` of its end-of-horizon value (0 if it never
  leaves the band);
- ``final_speed_rad_s``  wm at the end of the horizon;
- ``speed_drop_rad_s``   ``wm(before) - wm(final)``, the drop at the end of the horizon (negative:
  the speed rose, as in regen);
- ``min_speed_rad_s``, ``max_speed_rad_s`` after the step;
- ``vterm_sag_V``        ``Vterm(before) - extreme Vterm`` after the step, the extreme taken in the
  direction of the change (min when Vterm falls, max when it rises: negative in regen);
- ``vc_change_V``        ``Vc(final) - Vc(before)``;  ``vc_initial_rate_V_s`` dVc/dt just after
  the step (the step cannot move ``Vc`` instantly: it is a capacitor voltage);
- ``soc_change``         ``SOC(final) - SOC(0)`` over the whole horizon.
(``Vc``, ``SOC`` and ``Vterm`` metrics are present only when the model has those signals, so the
drivetrain-only model is measured with the same function.)
- ``ia_oscillation_count`` sign changes of ``ia - final`` after the step beyond the 2 % band: 0 for
  a response without oscillation.
- ``equilibrium_current_A``, ``equilibrium_speed_rad_s``: ia and wm at the equilibrium under the
  post-step inputs (SOC held at its value at the step; horizon-independent);
  ``equilibrium_speed_drop_rad_s`` ``wm(before) - wm_eq``; ``equilibrium_vterm_sag_V``
  ``Vterm(before) - Vterm_eq`` (the quasi-static sag, through ``Rs + Rth``).  Present when the
  simulation carries its system (``model.core.simulate`` sets it).

Also here: :func:`rise_time` (the time an output takes to do a share, default 63 %, of its change
between two equilibria after an input step, from the exact solution rather than the samples) and
:func:`load_step_response` (the load-torque step on any model with inputs ``[Voc, T_load]``, e.g.
the drivetrain-only one).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.optimize

from .modes import ORIGIN_TOL
from ..core.equilibria import equilibrium
from ..core.simulate import Simulation, simulate, step_inputs, time_grid
from ..core.zoh import discretise
from ..core.statespace import INPUTS
from ..core.system import System, is_linear

__all__ = ["step_metrics", "rise_time", "load_step_response", "step_overshoot_pct", "SETTLING_BAND", "RISE_SHARE",
           "RISE_POINTS_PER_DECADE", "OVERSHOOT_POINTS_PER_DECADE"]

SETTLING_BAND = 0.02
#: the share of the change that defines the rise time: 1 - 1/e (63 %), the time constant of a first-order lag
RISE_SHARE = 1.0 - math.exp(-1.0)
#: samples per decade of the geometric grid on which :func:`rise_time` looks for the first crossing
RISE_POINTS_PER_DECADE = 12


def step_metrics(sim: Simulation, t_step: float) -> dict[str, float]:
    t = sim.t
    after = t >= t_step
    if not after.any() or after.all():
        raise ValueError(f"t_step = {t_step}: must lie inside the simulated horizon ({t[0]}, {t[-1]})")
    k0 = int(np.nonzero(after)[0][0])          # first sample with the new input
    ia, wm = sim["ia"], sim["wm"]
    i0, i_final = float(ia[k0]), float(ia[-1])  # ia is continuous: ia[k0] is the pre-step value
    change = i_final - i0
    seg = ia[k0:]
    peak = float(seg.max() if change >= 0 else seg.min())
    overshoot = 100.0 * max(0.0, (peak - i_final) / change) if change != 0 else 0.0
    band = SETTLING_BAND * abs(change)
    outside = np.nonzero(np.abs(seg - i_final) > band)[0]
    settling = float(t[k0 + outside[-1] + 1] - t[k0]) if outside.size and k0 + outside[-1] + 1 < t.size else 0.0
    dev = seg - i_final
    big = dev[np.abs(dev) > band]
    oscillations = int(np.sum(np.diff(np.sign(big)) != 0)) if big.size > 1 else 0
    out = {
        "initial_current_A": i0,
        "peak_current_A": peak,
        "final_current_A": i_final,
        "overshoot_pct": overshoot,
        "settling_time_2pct_s": settling,
        "ia_oscillation_count": oscillations,
        "initial_speed_rad_s": float(wm[k0]),
        "final_speed_rad_s": float(wm[-1]),
        "speed_drop_rad_s": float(wm[k0] - wm[-1]),
        "min_speed_rad_s": float(wm[k0:].min()),
        "max_speed_rad_s": float(wm[k0:].max()),
    }
    names = sim.outputs + sim.states
    if "Vc" in names:
        vc = sim["Vc"]
        out["vc_change_V"] = float(vc[-1] - vc[k0])
        out["vc_initial_rate_V_s"] = float((vc[k0 + 1] - vc[k0]) / (t[k0 + 1] - t[k0]))
    if "SOC" in names:
        out["soc_change"] = float(sim["SOC"][-1] - sim["SOC"][0])
    if "Vterm" in names:
        vt = sim["Vterm"]
        before = float(vt[k0 - 1]) if k0 > 0 else float(vt[k0])
        # the extreme in the direction of the change: a dip when loading, a rise in regen
        extreme = float(vt[k0:].min() if vt[-1] <= before else vt[k0:].max())
        out["vterm_before_V"] = before
        out["vterm_sag_V"] = before - extreme
        out["vterm_final_V"] = float(vt[-1])
    out.update(_equilibrium_metrics(sim, k0))
    return out


def _equilibrium_metrics(sim: Simulation, k0: int) -> dict[str, float]:
    """Where the step leads, independent of the horizon: the equilibrium under the post-step inputs
    (``u[-1]``) with the integrator states (SOC) held at their value at the step.  Empty when the
    simulation does not carry its system."""
    sys = sim.system
    if sys is None:
        return {}
    held = {name: float(sim.x[k0, j]) for j, name in enumerate(sim.states)}
    x_eq, _ = equilibrium(sys, sim.u[-1], held)
    if is_linear(sys):
        y_eq = np.asarray(sys.C, float) @ x_eq + np.asarray(sys.D, float) @ sim.u[-1]
    else:
        y_eq = np.asarray(sys.output(float(sim.t[-1]), x_eq, sim.u[-1]), float)

    def at_eq(name):
        if name in sim.outputs:
            return float(y_eq[sim.outputs.index(name)])
        return float(x_eq[sim.states.index(name)])

    out = {"equilibrium_current_A": at_eq("ia"), "equilibrium_speed_rad_s": at_eq("wm")}
    out["equilibrium_speed_drop_rad_s"] = float(sim["wm"][k0]) - out["equilibrium_speed_rad_s"]
    if "Vterm" in sim.outputs:
        vt = sim["Vterm"]
        before = float(vt[k0 - 1]) if k0 > 0 else float(vt[k0])
        out["equilibrium_vterm_sag_V"] = before - at_eq("Vterm")
    return out


def _output_row(sys: System, output: str) -> tuple[np.ndarray, np.ndarray]:
    """``(c, d)`` with ``output = c @ x + d @ u``: an output of ``sys``, else one of its states."""
    if output in sys.output_labels:
        k = list(sys.output_labels).index(output)
        return np.asarray(sys.C, float)[k], np.asarray(sys.D, float)[k]
    if output in sys.state_labels:
        n, m = np.asarray(sys.B).shape
        return np.eye(n)[list(sys.state_labels).index(output)], np.zeros(m)
    raise KeyError(f"{output!r}: not an output or state of {sys.name}")


def rise_time(sys: System, u_before: np.ndarray, u_after: np.ndarray, output: str,
              share: float = RISE_SHARE, integrators: dict[str, float] | None = None,
              points_per_decade: int = RISE_POINTS_PER_DECADE) -> float:
    """Rise time [s] of ``output`` after the inputs step from ``u_before`` to ``u_after`` at t = 0.

    The system starts at the equilibrium under ``u_before`` (:func:`model.equilibrium`, pure
    integrators such as SOC held at ``integrators``); the rise time is the first time at which
    ``output`` has done ``share`` (default 1 - 1/e, 63 %) of its change to the equilibrium under
    ``u_after``.  Found on a geometric grid from 1 % of the fastest to 50 of the slowest time
    constants (``points_per_decade`` evenly spaced samples per decade, one matrix exponential per
    decade in :func:`model.simulate`, exact at the samples), then refined with ``brentq`` on the
    exact solution ``x(t) = Ad(t) x0 + Bd(t) u_after`` (relative tolerance 1e-9).

    ``nan`` if the output has no change between the two equilibria, ``sys`` has no dynamic pole, or
    the share is not reached within the grid; ``0.0`` if a feedthrough (``D``) takes it there at once.
    """
    r = _input_step(sys, u_before, u_after, output, integrators, points_per_decade)
    if r is None:
        return math.nan
    t, done, x0, u1, c, d, y0, change = r
    k = np.nonzero(done >= share)[0]
    if not k.size:
        return math.nan
    if k[0] == 0:
        return 0.0
    A, B = np.asarray(sys.A, float), np.asarray(sys.B, float)

    def f(tt):
        Ad, Bd = discretise(A, B, tt)
        return (c @ (Ad @ x0 + Bd @ u1) + d @ u1 - y0) / change - share

    return float(scipy.optimize.brentq(f, t[k[0] - 1], t[k[0]], xtol=1e-9 * t[k[0]], rtol=1e-9))


def _input_step(sys, u_before, u_after, output: str, integrators, points_per_decade: int):
    """The response of ``output`` to an input step at t = 0 from the equilibrium under ``u_before``,
    normalised to its change between the two equilibria, sampled exactly decade by decade from 1 %
    of the fastest to 50 slowest time constants (``points_per_decade`` evenly spaced samples per
    decade: one matrix exponential per decade in :func:`model.simulate`).  ``None`` without a
    change or without a dynamic pole; else ``(t, done, x0, u_after, c, d, y0, change)``."""
    u0, u1 = np.asarray(u_before, float), np.asarray(u_after, float)
    c, d = _output_row(sys, output)
    x0, _ = equilibrium(sys, u0, integrators)
    x1, _ = equilibrium(sys, u1, integrators)
    y0 = c @ x0 + d @ u0
    change = (c @ x1 + d @ u1) - y0
    lam = np.linalg.eigvals(np.asarray(sys.A, float))
    lam = lam[np.abs(lam) > ORIGIN_TOL]
    if change == 0 or not lam.size:
        return None
    k_lo = math.floor(math.log10(0.01 / np.abs(lam).max()))
    k_hi = math.ceil(math.log10(50.0 / np.abs(lam).min()))
    frac = 1.0 + 9.0 * np.arange(points_per_decade) / points_per_decade
    t = np.concatenate([[0.0], *(10.0 ** k * frac for k in range(k_lo, k_hi)), [10.0 ** k_hi]])
    sim = simulate(sys, t, np.tile(u1, (t.size, 1)), x0)
    y = sim.x @ c + u1 @ d
    return t, (y - y0) / change, x0, u1, c, d, y0, change


def load_step_response(sys: System, *, Voc: float, T_before: float, T_after: float, t_step: float,
                       horizon: float, dt: float, x0: np.ndarray | None = None,
                       integrators: dict[str, float] | None = None, meta: dict | None = None) -> Simulation:
    """The load-torque step ``T_before -> T_after`` [N m] at ``t_step`` [s] at constant ``Voc`` [V],
    on any model with inputs ``[Voc, T_load]`` (the unified or the drivetrain-only one).

    The grid is :func:`model.time_grid` (``dt`` [s] up to ``horizon`` [s], the step on the grid),
    the inputs :func:`model.step_inputs`; the start is ``x0`` or, if ``None``, the equilibrium under
    the pre-step inputs (:func:`model.equilibrium`, integrators held at ``integrators``).  Simulated
    exactly by :func:`model.simulate`.
    """
    if tuple(sys.input_labels) != INPUTS:
        raise ValueError(f"{sys.name}: inputs {list(sys.input_labels)}, expected {list(INPUTS)}")
    t = time_grid(horizon, dt, [t_step])
    u = step_inputs(t, Voc, T_before, T_after, t_step)
    if x0 is None:
        x0, _ = equilibrium(sys, np.array([Voc, T_before]), integrators)
    return simulate(sys, t, u, x0, meta=meta)


#: samples per decade of the time grid of :func:`step_overshoot_pct`
OVERSHOOT_POINTS_PER_DECADE = 200


def step_overshoot_pct(sys, u_before, u_after, output: str, integrators: dict[str, float] | None = None) -> float:
    """Overshoot [%] of ``output`` after the inputs step from ``u_before`` to ``u_after`` at t = 0, from
    the equilibrium under ``u_before`` (:func:`model.equilibrium`, ``integrators`` held):
    ``100 max(0, max_t (y(t) - y0) / (y1 - y0) - 1)`` with ``y1`` the equilibrium under ``u_after``.
    Sampled exactly (:func:`model.simulate`) decade by decade from 1 % of the fastest to 50 of the
    slowest time constants, :data:`OVERSHOOT_POINTS_PER_DECADE` evenly spaced samples per decade (spacing
    <= 4.5 % of the time, fine enough for the first peak of any pair); 0 without a change."""
    r = _input_step(sys, u_before, u_after, output, integrators, OVERSHOOT_POINTS_PER_DECADE)
    if r is None:
        return 0.0
    done = r[1]
    return float(100.0 * max(0.0, float(np.max(done)) - 1.0))
