"""Exact simulation of the LTI models, equilibria and the studies' input scenarios.

Inputs are piecewise constant: ``u[k]`` is held on ``[t[k], t[k+1])`` (zero-order hold).  For
such inputs the zero-order-hold discretisation ``x[k+1] = Ad x[k] + Bd u[k]``, with
``[[Ad, Bd], [0, I]] = expm([[A, B], [0, 0]] h)``, is the exact solution at the sample times,
whatever the stiffness; the grid may be non-uniform (one matrix exponential per distinct step).
A step input is exact when its switching time is a grid point: :func:`time_grid` puts every
breakpoint on the grid.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import control as ct
import numpy as np
import pandas as pd
import scipy.linalg

from .parameters import Parameters
from .statespace import SIGNAL_UNITS

__all__ = ["Simulation", "simulate", "time_grid", "step_inputs", "equilibrium", "integrator_states",
           "discretise"]


@dataclass(frozen=True)
class Simulation:
    """A simulated trajectory: sample times, inputs, states and outputs as named arrays."""

    t: np.ndarray                      # [s], shape (n,)
    u: np.ndarray                      # shape (n, n_inputs); u[k] held on [t[k], t[k+1])
    x: np.ndarray                      # shape (n, n_states)
    y: np.ndarray                      # shape (n, n_outputs)
    inputs: tuple[str, ...]
    states: tuple[str, ...]
    outputs: tuple[str, ...]
    meta: dict = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        """A signal by name: an output, else a state, else an input."""
        for names, arr in ((self.outputs, self.y), (self.states, self.x), (self.inputs, self.u)):
            if name in names:
                return arr[:, names.index(name)]
        raise KeyError(f"{name!r}: not a signal; have {self.outputs + self.states + self.inputs}")

    def to_frame(self, units: bool = True) -> pd.DataFrame:
        """``t_s`` then inputs, then outputs (which include the states), units in column names."""
        cols = {"t_s" if units else "t": self.t}
        for name in self.inputs + tuple(o for o in self.outputs) + tuple(s for s in self.states if s not in self.outputs):
            cols[_col(name) if units else name] = self[name]
        return pd.DataFrame(cols)


def _col(name: str) -> str:
    unit = SIGNAL_UNITS.get(name, "")
    suffix = {"V": "V", "A": "A", "rad/s": "rad_s", "1": "", "N m": "Nm"}.get(unit, unit.replace(" ", "").replace("/", "_"))
    return f"{name}_{suffix}" if suffix else name


_DISCRETE_CACHE: dict = {}


def discretise(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation ``(Ad, Bd)`` of ``(A, B)`` for step ``h`` [s]."""
    Ad, phi1 = _phi(A, h)
    return Ad, phi1 @ B


def _phi(A: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """``e^{A h}`` and ``Phi1 = int_0^h e^{A s} ds`` from one block exponential."""
    n = A.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n], M[:n, n:] = A, np.eye(n)
    E = expm_balanced(M * h)
    return E[:n, :n], E[:n, n:]


def expm_balanced(M: np.ndarray) -> np.ndarray:
    """``expm(M)`` computed on a diagonally balanced similar matrix ``D^-1 M D``.

    The model's entries span ten decades (1/La = 1e3, 1/Qnom = 2.8e-6); without balancing, the
    small entries of the exponential (the SOC row) carry the error of the large ones.  The
    similarity is exact (powers of two), so this changes rounding only.
    """
    _, (scale, _) = scipy.linalg.matrix_balance(M, permute=False, separate=True)
    Mb = M * (1.0 / scale)[:, None] * scale[None, :]
    return scipy.linalg.expm(Mb) * scale[:, None] * (1.0 / scale)[None, :]


def time_grid(horizon: float, dt: float, breakpoints=()) -> np.ndarray:
    """Uniform grid ``0, dt, ..., horizon`` with every breakpoint in ``(0, horizon)`` added exactly."""
    if not (np.isfinite(horizon) and horizon > 0):
        raise ValueError(f"horizon = {horizon!r}: must be finite and > 0")
    if not (np.isfinite(dt) and 0 < dt <= horizon):
        raise ValueError(f"dt = {dt!r}: must be finite, > 0 and <= horizon ({horizon})")
    n = int(np.floor(horizon / dt * (1 + 1e-12)))   # whole steps that fit (rounding-tolerant)
    t = np.linspace(0.0, n * dt, n + 1)
    if horizon - t[-1] > 1e-9 * dt:
        t = np.append(t, horizon)                      # a last, shorter step ends exactly at the horizon
    else:
        t[-1] = horizon
    extra = [b for b in breakpoints if 0 < b < horizon]
    if extra:
        t = np.union1d(t, extra)
        # merge points closer than 1e-9 dt to a breakpoint (rounding twins)
        keep = np.concatenate([[True], np.diff(t) > 1e-9 * dt])
        t = t[keep]
        for b in extra:
            t[np.argmin(abs(t - b))] = b
    return t


def step_inputs(t: np.ndarray, Voc: float, T_before: float, T_after: float, t_step: float) -> np.ndarray:
    """Inputs ``[Voc, T_load]``: constant ``Voc``; ``T_load`` steps from ``T_before`` to ``T_after`` at ``t_step``."""
    u = np.empty((t.size, 2))
    u[:, 0] = Voc
    u[:, 1] = np.where(t < t_step, T_before, T_after)
    return u


def simulate(sys: ct.StateSpace, t: np.ndarray, u: np.ndarray, x0: np.ndarray, meta: dict | None = None) -> Simulation:
    """Exact response of ``sys`` to piecewise-constant ``u`` (shape ``(len(t), n_inputs)``) from ``x0``."""
    t = np.asarray(t, float)
    u = np.asarray(u, float)
    A, B = np.asarray(sys.A, float), np.asarray(sys.B, float)
    C, D = np.asarray(sys.C, float), np.asarray(sys.D, float)
    n = A.shape[0]
    x0 = np.asarray(x0, float)
    if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0) or not np.all(np.isfinite(t)):
        raise ValueError("t: must be a finite, strictly increasing 1-D array of at least 2 samples")
    if u.shape != (t.size, B.shape[1]):
        raise ValueError(f"u: shape {u.shape}, expected {(t.size, B.shape[1])}")
    if x0.shape != (n,):
        raise ValueError(f"x0: shape {x0.shape}, expected {(n,)}")
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(x0))):
        raise ValueError("u and x0: must be finite")
    h = np.diff(t)
    # distinct steps, to rounding: one exact discretisation each
    keys = np.round(h / h.max(), 12)
    uniq, inverse = np.unique(keys, return_inverse=True)
    mats = [_phi(A, h[np.argmax(keys == k)]) for k in uniq]
    # Propagate the deviation dx = x - x0: dx[k+1] = Ad dx[k] + Phi1 (A x0 + B u[k]), since
    # Ad - I = Phi1 A and Bd = Phi1 B.  A state that moves little relative to its size (SOC near 1,
    # Vc near Voc) keeps its full precision, and an equilibrium start (A x0 + B u = 0 up to
    # rounding) injects no drift.
    drive = np.empty((t.size - 1, n))
    f0 = u[:-1] @ B.T + A @ x0
    for j, (Ad, phi1) in enumerate(mats):
        sel = inverse == j
        drive[sel] = f0[sel] @ phi1.T
    # The recursion accumulates in extended precision (np.longdouble): over 1e5 steps float64
    # round-off in a running sum such as SOC grows to ~1e-11 relative; this keeps it near 1e-15.
    Ads = [m[0].astype(np.longdouble) for m in mats]
    drive = drive.astype(np.longdouble)
    dx = np.empty((t.size, n), dtype=np.longdouble)
    dx[0] = 0.0
    di = dx[0]
    for k in range(t.size - 1):
        di = Ads[inverse[k]] @ di + drive[k]
        dx[k + 1] = di
    x = (x0 + dx).astype(float)
    y = x @ C.T + u @ D.T
    return Simulation(t=t, u=u, x=x, y=y, inputs=tuple(sys.input_labels), states=tuple(sys.state_labels),
                      outputs=tuple(sys.output_labels), meta=dict(meta or {}))


def integrator_states(sys: ct.StateSpace) -> list[int]:
    """Indices of states that feed nothing (zero column of ``A``): pure integrators such as SOC."""
    A = np.asarray(sys.A, float)
    return [j for j in range(A.shape[1]) if not np.any(A[:, j])]


def equilibrium(sys: ct.StateSpace, u: np.ndarray, integrators: dict[str, float] | None = None) -> tuple[np.ndarray, dict[str, float]]:
    """Equilibrium of the states that are not pure integrators, for constant inputs ``u``.

    Pure integrators (SOC) have no equilibrium under load; they are held at the values given in
    ``integrators`` (default 0) and their constant drift rate ``d/dt`` is returned.
    Returns ``(x_eq, drift)`` with ``drift = {state: rate per second}``.
    """
    A, B = np.asarray(sys.A, float), np.asarray(sys.B, float)
    u = np.asarray(u, float)
    names = list(sys.state_labels)
    free = integrator_states(sys)
    keep = [j for j in range(A.shape[0]) if j not in free]
    x = np.zeros(A.shape[0])
    for j in free:
        x[j] = (integrators or {}).get(names[j], 0.0)
    Akk = A[np.ix_(keep, keep)]
    if np.linalg.matrix_rank(Akk) < len(keep):
        raise ValueError(f"{sys.name}: no unique equilibrium (singular A without the integrator states)")
    x[keep] = np.linalg.solve(Akk, -(B[keep] @ u))
    rate = A @ x + B @ u
    return x, {names[j]: float(rate[j]) for j in free}
