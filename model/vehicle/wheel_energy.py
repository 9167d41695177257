"""Wheel power and energy over a speed trace: the continuous (exact) integral and FASTSim's
discretisation (:mod:`model.vehicle.road` has the road load these integrate)."""

from __future__ import annotations

import math

import numpy as np

from ..core.parameters import show_value
from .road import Vehicle

__all__ = ["wheel_power", "wheel_power_fastsim", "wheel_energy_fastsim", "wheel_energy_continuous"]


def _trace(t, v, grade, vehicle: Vehicle):
    t = np.asarray(t, float)
    v = np.asarray(v, float)
    if t.ndim != 1 or t.shape != v.shape or t.size < 2:
        raise ValueError(f"t and v must be 1-D arrays of the same length >= 2, got shapes {t.shape}, {v.shape}")
    if not (np.isfinite(t).all() and np.isfinite(v).all()):
        raise ValueError("t and v must be finite")
    if not (np.diff(t) > 0).all():
        i = int(np.argmin(np.diff(t) > 0))
        raise ValueError(f"t must increase strictly: t[{i}] = {show_value(t[i])}, t[{i + 1}] = {show_value(t[i + 1])}")
    if (v < 0).any():
        i = int(np.argmax(v < 0))
        raise ValueError(f"v[{i}] = {show_value(v[i])}: a speed trace must be >= 0 (forward driving)")
    g = np.full(t.shape, vehicle.grade) if grade is None else np.broadcast_to(np.asarray(grade, float), t.shape)
    return t, v, g


def wheel_power(vehicle: Vehicle, v, a, grade=None):
    """The continuous-time wheel power [W]: ``P = (m + n Jw / r^2) a v + F(v) v`` (the rotor excluded)."""
    return (vehicle.equivalent_mass * a + vehicle.road_load_force(v, grade)) * v


def wheel_power_fastsim(vehicle: Vehicle, t, v, grade=None) -> dict[str, np.ndarray]:
    """FASTSim 3's per-step wheel (tractive) power [W] and its terms, one value per sample.

    Keys ``accel``, ``wheel_inertia``, ``drag``, ``rolling``, ``grade``, ``total``; sample ``i``
    holds the power of the step from ``t_{i-1}`` to ``t_i`` (row 0 is 0, FASTSim's initial state).
    ``grade`` per sample (the step's end sample, ``cyc.grade[i]``) or ``None`` for the vehicle's.
    """
    t, v, g = _trace(t, v, grade, vehicle)
    dt, v0, v1 = np.diff(t), v[:-1], v[1:]
    vbar = 0.5 * (v0 + v1)
    cos, sin = vehicle._grade(g[1:])
    r, m, mg = vehicle.wheel_radius, vehicle.mass, vehicle.mass * vehicle.gravity
    terms = {
        "accel": m * (v1 ** 2 - v0 ** 2) / (2 * dt),
        "wheel_inertia": vehicle.num_wheels * vehicle.wheel_inertia * ((v1 / r) ** 2 - (v0 / r) ** 2) / (2 * dt),
        "drag": 0.5 * vehicle.air_density * vehicle.drag_coef * vehicle.frontal_area * vbar ** 3,
        "rolling": vehicle.rr_coef * mg * cos * vbar,
        "grade": mg * sin * vbar,
    }
    terms["total"] = terms["accel"] + terms["wheel_inertia"] + terms["drag"] + terms["rolling"] + terms["grade"]
    return {k: np.concatenate([[0.0], x]) for k, x in terms.items()}


def wheel_energy_fastsim(vehicle: Vehicle, t, v, grade=None) -> dict[str, float]:
    """Wheel energies [J] of :func:`wheel_power_fastsim`, rectangle rule ``sum P_i dt_i`` (FASTSim's).

    ``positive_J`` (tractive energy, the sum of the positive steps), ``negative_J`` (<= 0, the
    braking demand), ``net_J``, and each term's net energy (``accel_J``, ``wheel_inertia_J``,
    ``drag_J``, ``rolling_J``, ``grade_J``).
    """
    P = wheel_power_fastsim(vehicle, t, v, grade)
    dt = np.diff(np.asarray(t, float), prepend=float(np.asarray(t, float)[0]))
    out = {"positive_J": float(np.sum(np.maximum(P["total"], 0.0) * dt)),
           "negative_J": float(np.sum(np.minimum(P["total"], 0.0) * dt)),
           "net_J": float(np.sum(P["total"] * dt))}
    out.update({f"{k}_J": float(np.sum(P[k] * dt)) for k in ("accel", "wheel_inertia", "drag", "rolling", "grade")})
    return out


#: two-point Gauss-Legendre nodes and weights on [0, 1]: exact for the cubic P(t) of a linear speed
_GAUSS_X = np.array([0.5 - 0.5 / math.sqrt(3.0), 0.5 + 0.5 / math.sqrt(3.0)])
_GAUSS_W = np.array([0.5, 0.5])


def _cubic_integral(P, v0, a, t0, t1):
    """``integral_{t0}^{t1} P(v0 + a tau) d tau`` per step, exact for a cubic ``P`` (Gauss-Legendre, 2 points)."""
    h = t1 - t0
    tau = t0[:, None] + h[:, None] * _GAUSS_X[None, :]
    return h * (P(v0[:, None] + a[:, None] * tau) * _GAUSS_W[None, :]).sum(axis=1)


def wheel_energy_continuous(vehicle: Vehicle, t, v, grade=None) -> dict[str, float]:
    """Wheel energies [J] of the continuous-time power over the piecewise-linear speed trace, exactly.

    Over step ``i`` the acceleration ``a_i = (v_i - v_{i-1}) / dt_i`` is constant and
    ``P(v) = v (alpha_i + c v^2)``, ``alpha_i = (m + n Jw/r^2) a_i + F_rolling + F_grade``,
    ``c = rho Cd A / 2``; ``P`` changes sign at most once in the step, at ``v* = sqrt(-alpha_i / c)``.
    Keys as :func:`wheel_energy_fastsim` (``drag_J`` is ``c integral v^3 dt``), plus the two parts
    of ``positive_J`` minus FASTSim's: ``drag_quadrature_J`` (from ``integral v^3 dt`` against
    ``vbar^3 dt``, on the steps' net energies) and ``clipping_J`` (the positive parts of steps whose
    power changes sign); they add up to the difference exactly (to rounding).
    """
    t, v, g = _trace(t, v, grade, vehicle)
    dt, v0, v1 = np.diff(t), v[:-1], v[1:]
    a = (v1 - v0) / dt
    cos, sin = vehicle._grade(g[1:])
    mg = vehicle.mass * vehicle.gravity
    c = 0.5 * vehicle.air_density * vehicle.drag_coef * vehicle.frontal_area
    F0 = vehicle.rr_coef * mg * cos + mg * sin
    alpha = vehicle.equivalent_mass * a + F0

    def P(vv):
        return vv * (alpha[:, None] + c * vv * vv)

    zero = np.zeros_like(dt)
    net_steps = _cubic_integral(P, v0, a, zero, dt)
    # the positive part: P >= 0 where alpha + c v^2 >= 0 (v >= 0)
    lo, hi = zero.copy(), dt.copy()
    neg = alpha < 0
    with np.errstate(divide="ignore", invalid="ignore"):
        vstar = np.sqrt(np.where(neg & (c > 0), -alpha / c, np.inf))
        tstar = np.clip(np.where(a != 0, (vstar - v0) / a, 0.0), 0.0, dt)
    up, down, flat = neg & (a > 0), neg & (a < 0), neg & (a == 0)
    lo = np.where(up, tstar, lo)
    hi = np.where(down, tstar, hi)
    hi = np.where(flat & ~(v0 > vstar), 0.0, hi)       # a flat step with P < 0 throughout
    hi = np.where(neg & (c == 0), 0.0, hi)             # no drag: P has the sign of alpha throughout
    hi = np.maximum(hi, lo)
    pos_steps = np.maximum(_cubic_integral(P, v0, a, lo, hi), 0.0)

    fs = wheel_power_fastsim(vehicle, t, v, grade)["total"][1:] * dt
    drag_steps = c * _cubic_integral(lambda vv: vv ** 3 + 0.0 * alpha[:, None], v0, a, zero, dt)
    m_eff = vehicle.equivalent_mass
    out = {"positive_J": float(pos_steps.sum()),
           "negative_J": float((net_steps - pos_steps).sum()),
           "net_J": float(net_steps.sum()),
           "accel_J": float(np.sum(vehicle.mass * (v1 ** 2 - v0 ** 2) / 2)),
           "wheel_inertia_J": float(np.sum((m_eff - vehicle.mass) * (v1 ** 2 - v0 ** 2) / 2)),
           "drag_J": float(drag_steps.sum()),
           "rolling_J": float(np.sum(vehicle.rr_coef * mg * cos * (v0 + v1) / 2 * dt)),
           "grade_J": float(np.sum(mg * sin * (v0 + v1) / 2 * dt))}
    # positive_J - FASTSim's positive_J, in two parts
    quad = np.maximum(net_steps, 0.0) - np.maximum(fs, 0.0)
    out["drag_quadrature_J"] = float(quad.sum())
    out["clipping_J"] = float((pos_steps - np.maximum(net_steps, 0.0)).sum())
    return out
