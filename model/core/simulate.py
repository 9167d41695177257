"""One simulation API for linear and nonlinear systems, and the studies' input scenarios.

:func:`simulate` takes a :class:`model.core.system.System` (or a python-control system, wrapped):
a linear one is simulated exactly (zero-order hold, below), a nonlinear one (the project's
:func:`model.core.subsystems.nonlinear_battery`, a composition with one, or a system a user builds
with ``ct.nlsys``) by a stiff integrator; both return the same :class:`Simulation` with named
signals.  :func:`model.core.equilibria.linearize` (re-exported here) turns a nonlinear system into the
linear :class:`System` that the analysis functions (:func:`model.modes`,
:func:`model.frequency_response`, :func:`model.bandwidth`, :func:`equilibrium`) take.

Nonlinear systems are integrated by ``scipy.integrate.solve_ivp`` (stiff ``Radau`` by default;
``BDF`` and ``LSODA`` also fit these stiff models), one call per stretch of constant input, so no
step straddles an input jump; the deviation ``x - x0`` is integrated, so a state that moves little
relative to its size (SOC near 1) keeps its precision.  Tolerances: ``rtol = 1e-9`` and
``atol = 1e-9`` in each state's unit, on the deviation (both settable: ``simulate(..., rtol=,
atol=)``, ``atol`` also per state); the error at the samples is then about ``rtol`` times the
size of the excursion.
With ``carry=True`` the stretches are integrated by one Radau IIA carried across them
(:mod:`model.core.radau`: step size, Jacobian and Newton's state go on; for inputs that change every
few steps, such as a drive cycle's), and ``quadratures=`` integrates given integrands along the
solution (:func:`simulate`).
A stretch on which the default ``Radau`` fails (its Newton iteration can overflow on a very stiff,
strongly driven loop) is solved again by ``BDF`` at the same tolerances; the simulation's ``meta``
then lists it under ``BDF_fallback`` (start, end, Radau's reason).  Any other failure raises.

Inputs are piecewise constant: ``u[k]`` is held on ``[t[k], t[k+1])`` (zero-order hold).  For
such inputs the zero-order-hold discretisation ``x[k+1] = Ad x[k] + Bd u[k]``, with
``[[Ad, Bd], [0, I]] = expm([[A, B], [0, 0]] h)``, is the exact solution at the sample times,
whatever the stiffness; the grid may be non-uniform (one matrix exponential per distinct step).
A step input is exact when its switching time is a grid point: :func:`time_grid` puts every
breakpoint on the grid.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from .equilibria import equilibrium, integrator_states, linearize  # noqa: F401 (re-exported)
from .system import System, as_system, is_linear
from .parameters import show_value
from .stretches import FALLBACK, integrate_stretches, output_function  # noqa: F401 (FALLBACK re-exported)
from .statespace import SIGNAL_UNITS
from .zoh import discretise, phi_matrices, run_blocks  # noqa: F401 (discretise: re-exported, in __all__)

__all__ = ["Simulation", "simulate", "time_grid", "step_inputs", "equilibrium", "integrator_states",
           "discretise", "linearize", "is_linear", "RTOL", "ATOL", "METHOD"]

#: Default tolerances and method of the nonlinear integrator (see the module docstring).
RTOL, ATOL, METHOD = 1e-9, 1e-9, "Radau"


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
    #: the system simulated (for its declarations: energy terms, internal signals); not compared
    system: System | None = field(default=None, repr=False, compare=False)

    def signal(self, name: str) -> np.ndarray:
        """Any signal: a name of :meth:`__getitem__`, or a qualified subsystem signal such as
        ``battery.iL`` of a composed system (computed from the states and inputs)."""
        try:
            return self[name]
        except KeyError:
            pass
        sys = self.system
        if sys is not None and name in sys.signals:
            if sys.signal_rows is not None:
                v = np.hstack([self.x, self.u]) @ sys.signal_rows[name]
                if self.meta.get("deviation") is False:          # absolute values of a linearised system
                    op = sys.info["operating_point"]
                    v = v - np.concatenate([op["x"], op["u"]]) @ sys.signal_rows[name] + op["signals"][name]
                return v
            j = sys.signals.index(name)
            return np.array([sys.signal_fn(tk, xk, uk)[j] for tk, xk, uk in zip(self.t, self.x, self.u)], dtype=float)
        raise KeyError(f"{name!r}: not a signal of this simulation; have "
                       f"{self.outputs + self.states + self.inputs + tuple(getattr(sys, 'signals', ()))}")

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


def time_grid(horizon: float, dt: float, breakpoints=()) -> np.ndarray:
    """Uniform grid ``0, dt, ..., horizon`` with every breakpoint in ``(0, horizon)`` added exactly."""
    if not (np.isfinite(horizon) and horizon > 0):
        raise ValueError(f"horizon = {show_value(horizon)}: must be finite and > 0")
    if not (np.isfinite(dt) and 0 < dt <= horizon):
        raise ValueError(f"dt = {show_value(dt)}: must be finite, > 0 and <= horizon ({horizon})")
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


def _check_args(sys, t, u, x0):
    t = np.asarray(t, float)
    u = np.asarray(u, float)
    x0 = np.asarray(x0, float)
    n, m = sys.nstates, sys.ninputs
    if u.ndim == 1 and m == 1 and u.shape == t.shape:
        u = u[:, None]
    if t.ndim != 1 or t.size < 2 or not np.all(np.isfinite(t)) or not (np.diff(t) > 0).all():
        raise ValueError("t: must be a finite, strictly increasing 1-D array of at least 2 samples")
    if u.shape != (t.size, m):
        raise ValueError(f"u: shape {u.shape}, expected {(t.size, m)} (one column per input {list(sys.input_labels)})")
    if x0.shape != (n,):
        raise ValueError(f"x0: shape {x0.shape}, expected {(n,)} (states {list(sys.state_labels)})")
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(x0))):
        raise ValueError("u and x0: must be finite")
    return t, u, x0


def simulate(sys, t: np.ndarray, u: np.ndarray, x0: np.ndarray, meta: dict | None = None, *,
             method: str = METHOD, rtol: float = RTOL, atol=ATOL, carry: bool = False, quadratures=None,
             quadrature_atol=None) -> Simulation:
    """Response of ``sys`` to piecewise-constant ``u`` (shape ``(len(t), n_inputs)``, ``u[k]`` held on
    ``[t[k], t[k+1])``) from ``x0``.

    A ``StateSpace`` is simulated exactly (zero-order hold; ``method``, ``rtol`` and ``atol`` do not
    apply); any other python-control I/O system is integrated by ``solve_ivp(method=method)`` with
    those tolerances (module docstring).  Both return a :class:`Simulation` with the system's signal
    names, ``meta`` (plus, for nonlinear systems, the solver, its tolerances and its step counts).

    Nonlinear systems only:

    ``carry``: with ``method="Radau"``, one Radau IIA integration carried across the input changes
    (:class:`model.core.radau.CarriedRadau`: step size, Jacobian and Newton's rate go on from one stretch
    to the next, each stretch still ends exactly at its input change) instead of a fresh
    ``solve_ivp`` per stretch; same method and tolerances, not the same steps.
    ``quadratures``: a callable ``q(t, x, u) -> 1-D array`` of integrands; their integrals along the
    solution over ``[t[0], t[-1]]`` are ``meta["quadratures"]`` (a list of floats).  With ``carry``
    by the Radau quadrature on each step's collocation stages (the method's own quadrature, exactly
    what extra states ``dQ/dt = q`` would give); otherwise (and on a stretch solved by the
    fallback) as extra states of the integration, reset to zero on each stretch, with the
    absolute tolerance ``quadrature_atol`` (one value or one per integrand; default ``atol``'s
    smallest value).
    """
    sys = as_system(sys)
    t, u, x0 = _check_args(sys, t, u, x0)
    if not is_linear(sys):
        return _simulate_nonlinear(sys, t, u, x0, meta, method, rtol, atol, carry, quadratures, quadrature_atol)
    A, B = np.asarray(sys.A, float), np.asarray(sys.B, float)
    C, D = np.asarray(sys.C, float), np.asarray(sys.D, float)
    n = A.shape[0]
    h = np.diff(t)
    # Runs of equal steps.  A uniform grid in floating point has steps that differ by its time
    # stamps' rounding (~1e-10 relative at t ~ 100 s): steps within STEP_RTOL of their neighbours
    # are one run, discretised once with the run's mean step (t_b - t_a)/(b - a), which puts every
    # sample on its time stamp to within that rounding.  Breakpoints and a shorter last step start
    # new runs; runs with the same step share one matrix exponential.
    if h.max() - h.min() <= STEP_RTOL * h.min():
        brk = np.empty(0, int)           # uniform: one run (the common case, checked in one pass)
    else:
        brk = np.nonzero(np.abs(np.diff(h)) > STEP_RTOL * np.maximum(h[1:], h[:-1]))[0] + 1
    starts = np.concatenate([[0], brk]).astype(int)
    ends = np.concatenate([brk, [h.size]]).astype(int)
    # Propagate the deviation s = x - x0: s[k+1] = Ad s[k] + Phi1 (A x0 + B u[k]), since
    # Ad - I = Phi1 A and Bd = Phi1 B.  A state that moves little relative to its size (SOC near 1,
    # Vc near Voc) keeps its full precision, and an equilibrium start (A x0 + B u = 0 up to
    # rounding) injects no drift.  Each run is one blocked matrix product (:func:`model.core.zoh.run_blocks`)
    # that writes the states and the outputs that are not states, side by side, once.
    p0 = _state_prefix(C, D)             # outputs[:p0] are the states[:p0] themselves
    Cq, Dq = C[p0:], D[p0:]
    O = np.vstack([np.eye(n), Cq])
    P = np.vstack([np.zeros((n, B.shape[1])), Dq])
    z0 = O @ x0
    mats: dict = {}
    N = h.size
    Z = None
    s = np.zeros(n)
    for a, b in zip(starts, ends):
        step = (t[b] - t[a]) / (b - a)
        key = round(step / h.max(), 12)
        if key not in mats:
            mats[key] = phi_matrices(A, step)
        Ad, phi1 = mats[key]
        Zr, s = run_blocks(Ad, phi1 @ B, phi1 @ (A @ x0), O, P, z0, s, u[a:b])
        if a == 0 and b == N:
            Z = Zr[:N + 1]
        else:
            if Z is None:
                Z = np.empty((N + 1, O.shape[0]))
            Z[a:b + 1] = Zr[:b - a + 1]   # row b is overwritten by the next run (its input)
    Z[N, n:] += Dq @ u[N]                 # the last sample's feedthrough
    Z.flags.writeable = False
    x = Z[:, :n]
    y = Z[:, np.r_[0:p0, n:n + Cq.shape[0]]] if p0 < n else Z[:, :n + Cq.shape[0]]
    if p0 < n:
        y.flags.writeable = False
    return Simulation(t=t, u=u, x=x, y=y, inputs=tuple(sys.input_labels), states=tuple(sys.state_labels),
                      outputs=tuple(sys.output_labels), meta=dict(meta or {}), system=sys)


#: Relative difference below which consecutive steps count as one uniform step (grid rounding).
STEP_RTOL = 1e-9


def _state_prefix(C: np.ndarray, D: np.ndarray) -> int:
    """How many leading outputs are the leading states themselves (output i = state i: a unit row
    of ``C`` at column i, no feedthrough); those share the states' memory in a :class:`Simulation`."""
    k = 0
    while k < min(C.shape) and C[k, k] == 1.0 and np.count_nonzero(C[k]) == 1 and not np.any(D[k]):
        k += 1
    return k


def _simulate_nonlinear(sys, t, u, x0, meta, method, rtol, atol, carry=False, quadratures=None,
                        quadrature_atol=None) -> Simulation:
    if not (np.isfinite(rtol) and rtol > 0):
        raise ValueError(f"rtol = {show_value(rtol)}: must be finite and > 0")
    atol = np.broadcast_to(np.asarray(atol, float), x0.shape).copy()
    if not (np.all(np.isfinite(atol)) and np.all(atol > 0)):
        raise ValueError(f"atol = {show_value(atol)}: must be finite and > 0 (one value, or one per state)")
    if carry and method != METHOD:
        raise ValueError(f"carry: only with method = {METHOD!r} (got {method!r})")
    quad_atol = None
    if quadratures is not None:
        quad_atol = np.asarray(atol.min() if quadrature_atol is None else quadrature_atol, float)
        if not (np.all(np.isfinite(quad_atol)) and np.all(quad_atol > 0)):
            raise ValueError(f"quadrature_atol = {show_value(quad_atol)}: must be finite and > 0")
    x, info = integrate_stretches(sys, t, u, x0, method, rtol, atol, carry, quadratures, quad_atol,
                                  fallback=method == METHOD)
    out = output_function(sys) if carry else sys.output    # the default path as it was, bit for bit
    y = np.array([np.asarray(out(tk, xk, uk), float) for tk, xk, uk in zip(t, x, u)]).reshape(t.size, -1)
    return Simulation(t=t, u=u, x=x, y=y, inputs=tuple(sys.input_labels), states=tuple(sys.state_labels),
                      outputs=tuple(sys.output_labels), meta={**info, **dict(meta or {})}, system=sys)
