"""Linearisation and equilibria of any :class:`model.core.system.System` (linear: exact; nonlinear:
complex-step Jacobians, Newton on the states that are not pure integrators): the one equilibrium
solver of the project, whose callers state their own unknowns (:func:`equilibrium`)."""

from __future__ import annotations

import warnings

import control as ct
import numpy as np
import scipy.optimize

from .system import System, as_system, is_linear

__all__ = ["linearize", "equilibrium", "integrator_states"]


def _jacobians(fun, x: np.ndarray, u: np.ndarray, nout: int) -> tuple[np.ndarray, np.ndarray]:
    """d fun / dx and d fun / du at (x, u): complex step (exact to rounding for analytic functions,
    in particular for linear ones), else central differences."""
    n, m = x.size, u.size
    z = np.concatenate([x, u]).astype(complex)
    J = np.empty((nout, n + m))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", np.exceptions.ComplexWarning)
            h = 1e-30
            for j in range(n + m):
                zj = z.copy()
                zj[j] += 1j * h
                col = np.asarray(fun(zj[:n], zj[n:]))
                if not np.iscomplexobj(col):
                    raise TypeError("no complex result")
                J[:, j] = col.imag / h
    except (TypeError, ValueError, np.exceptions.ComplexWarning):
        zr = z.real
        for j in range(n + m):
            h = 1e-6 * max(1.0, abs(zr[j]))
            zp, zm = zr.copy(), zr.copy()
            zp[j] += h
            zm[j] -= h
            J[:, j] = (np.asarray(fun(zp[:n], zp[n:]), float) - np.asarray(fun(zm[:n], zm[n:]), float)) / (2 * h)
    return J[:, :n], J[:, n:]


def linearize(sys, x_eq, u_eq, name: str | None = None) -> System:
    """The LTI system ``d(dx)/dt = A dx + B du``, ``dy = C dx + D du`` of ``sys`` at ``(x_eq, u_eq)``,
    with the same state, input and output names (deviation variables).

    A ``StateSpace`` is returned as it is (a linear system is its own linearisation).  Otherwise
    the Jacobians are taken by complex step (``f(x + i h e_j).imag / h``, ``h = 1e-30``), exact to
    rounding for functions that accept complex numbers (so a nonlinear system with linear
    equations linearises *exactly* to its LTI twin), with central differences as the fallback.
    ``(x_eq, u_eq)`` need not be an equilibrium (then ``A dx + B du`` omits the drift ``f(x_eq, u_eq)``).

    The result keeps ``sys``'s signal names, physics declarations and ``info``: every signal of
    ``sys.signals`` gets its row (``d signal = row @ [dx; du]``, the Jacobian of the signals), and
    ``info["operating_point"]`` holds ``x``, ``u`` and the signals' values at the point (absolute
    signal = value + row @ [dx; du]).
    """
    sys = as_system(sys)
    if is_linear(sys):
        return sys
    x_eq, u_eq = np.asarray(x_eq, float), np.asarray(u_eq, float)
    if x_eq.shape != (sys.nstates,) or u_eq.shape != (sys.ninputs,):
        raise ValueError(f"x_eq, u_eq: shapes {x_eq.shape}, {u_eq.shape}, expected {(sys.nstates,)}, {(sys.ninputs,)}")
    A, B = _jacobians(lambda x, u: sys.dynamics(0.0, x, u), x_eq, u_eq, sys.nstates)
    C, D = _jacobians(lambda x, u: sys.output(0.0, x, u), x_eq, u_eq, sys.noutputs)
    lin = ct.ss(A, B, C, D, states=sys.state_labels, inputs=sys.input_labels, outputs=sys.output_labels,
                name=name or f"{sys.name}_linearized")
    rows, values = None, {}
    if sys.signal_fn is not None and sys.signals:
        Sx, Su = _jacobians(lambda x, u: sys.signal_fn(0.0, x, u), x_eq, u_eq, len(sys.signals))
        rows = {q: np.concatenate([Sx[i], Su[i]]) for i, q in enumerate(sys.signals)}
        values = dict(zip(sys.signals, np.asarray(sys.signal_fn(0.0, x_eq, u_eq), float).tolist()))
    op = {"x": x_eq.tolist(), "u": u_eq.tolist(), "signals": values}
    return System(ct=lin, physics=sys.physics, signals=tuple(rows or ()), signal_rows=rows, parts=sys.parts,
                  info={**sys.info, "operating_point": op})


def integrator_states(sys, x=None, u=None) -> list[int]:
    """Indices of states that feed nothing (zero column of ``A``): pure integrators such as SOC.

    For a nonlinear system, of its linearisation at ``(x, u)`` (default: zeros).
    """
    sys = as_system(sys)
    if not is_linear(sys):
        sys = linearize(sys, np.zeros(sys.nstates) if x is None else x, np.zeros(sys.ninputs) if u is None else u)
    A = np.asarray(sys.A, float)
    return [j for j in range(A.shape[1]) if not np.any(A[:, j])]


def equilibrium(sys: System, u: np.ndarray, integrators: dict[str, float] | None = None, *,
                unknowns=None, x_guess=None, scaled: bool = False, xtol: float = 1e-13, rest_tol: float | None = None,
                at: str | None = None) -> tuple[np.ndarray, dict[str, float]]:
    """Equilibrium of the states that are not pure integrators, for constant inputs ``u``: the
    project's one equilibrium solver (its callers state their own unknowns and starts).

    Pure integrators (SOC) have no equilibrium under load; they are held at the values given in
    ``integrators`` (default 0) and their constant drift rate ``d/dt`` is returned.
    Returns ``(x_eq, drift)`` with ``drift = {state: rate per second}``.

    A linear system (with none of the keywords below) is solved exactly, ``A_kk x_k = -B_k u`` on the
    states ``k`` that are not pure integrators.  Otherwise Newton (``scipy.optimize.root``, ``hybr``)
    on ``sys.dynamics`` (:func:`_equilibrium_nonlinear`), with the keywords:

    ``unknowns``: the names of the states solved for (default: every state but the pure integrators,
    found on the linearisation, and those named in ``integrators``); every other state is held at
    its value in ``integrators``, else in ``x_guess``, and its drift returned.
    ``x_guess``: the start (default zeros, plus a second start one Newton step from it on the exact
    complex-step Jacobian).  ``scaled``: Newton on ``x / max(|x_start|, 1)`` (states of very different
    sizes).  ``xtol``: ``hybr``'s relative step tolerance.  ``rest_tol``: accept the result (or, when
    Newton reports no convergence, the start) when ``max |dx_k/dt| / max(|x_k|, 1)`` over the unknowns
    is at most ``rest_tol`` [1/s], and raise ``ValueError`` otherwise (default ``None``: raise whenever
    Newton reports no convergence).  ``at``: the point, for the error message (default ``for u = ...``).
    """
    sys = as_system(sys)
    if not is_linear(sys) or unknowns is not None or x_guess is not None or scaled or rest_tol is not None:
        return _equilibrium_nonlinear(sys, u, integrators, x_guess, unknowns=unknowns, scaled=scaled, xtol=xtol,
                                      rest_tol=rest_tol, at=at)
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


def _equilibrium_nonlinear(sys, u, integrators, x_guess=None, *, unknowns=None, scaled=False, xtol=1e-13,
                           rest_tol=None, at=None):
    """Newton on the unknowns (default: the states that are not pure integrators, found on the
    linearisation, and not named in ``integrators``); the other states are held (at ``integrators``'
    values, else ``x_guess``'s, else 0) and their drift is returned: ``(x_eq, drift)`` like
    :func:`equilibrium`, whose docstring has the keywords."""
    u = np.asarray(u, float)
    names = list(sys.state_labels)
    x = np.zeros(sys.nstates) if x_guess is None else np.asarray(x_guess, float).copy()
    for j, name in enumerate(names):
        if integrators and name in integrators:
            x[j] = integrators[name]
    if unknowns is None:
        # held: the pure integrators, and any state the caller holds by name (SOC under an OCV(SOC)
        # curve feeds back, so it is no pure integrator, but it still has no equilibrium under load:
        # a quasi-static operating point holds it)
        free = sorted(set(integrator_states(sys, x, u)) | {j for j, n in enumerate(names) if integrators and n in integrators})
        for j in free:                                   # held: at integrators' value, else x_guess's (default 0)
            if integrators and names[j] in integrators:
                x[j] = integrators[names[j]]
    else:
        missing = [n for n in unknowns if n not in names]
        if missing:
            raise ValueError(f"unknowns {missing}: not states of {sys.name} (states: {names})")
        free = [j for j, n in enumerate(names) if n not in unknowns]
    keep = [j for j in range(sys.nstates) if j not in free]

    def f(xk):
        xx = x.copy()
        xx[keep] = xk
        return np.asarray(sys.dynamics(0.0, xx, u), float)[keep]

    starts = [x[keep].copy()]
    if x_guess is None and keep:
        # also from one Newton step on the exact (complex-step) Jacobian: from an all-zero guess the
        # scales differ by decades (wm ~ 1e3 rad/s, ia ~ 1 A) and a road load has a kink at rest
        A = np.asarray(linearize(sys, x, u).A)[np.ix_(keep, keep)]
        try:
            trial = x[keep] - np.linalg.solve(A, f(x[keep]))
            if np.all(np.isfinite(trial)):
                starts.insert(0, trial)
        except np.linalg.LinAlgError:
            pass
    scale = np.maximum(np.abs(starts[0]), 1.0) if scaled else None
    for start in starts:
        if scale is None:
            sol = scipy.optimize.root(f, start, method="hybr", options={"xtol": xtol})
        else:
            sol = scipy.optimize.root(lambda z: f(z * scale), start / scale, method="hybr", options={"xtol": xtol})
        if sol.success:
            break
    if rest_tol is None:
        if not sol.success:
            raise ValueError(f"{sys.name}: no equilibrium found for u = {u.tolist()}: {sol.message}")
        x[keep] = sol.x if scale is None else sol.x * scale
    else:
        # hybr often reports "not making good progress" from a start that is already at rest to rounding
        # (an analytic one); but a start that is not, with Newton failing, must not pass as an equilibrium
        if sol.success:
            x[keep] = sol.x if scale is None else sol.x * scale
        rest = float(np.max(np.abs(f(x[keep])) / np.maximum(np.abs(x[keep]), 1.0))) if keep else 0.0
        if not rest <= rest_tol:
            raise ValueError(f"no equilibrium of {sys.name} {at or f'for u = {u.tolist()}'}: the states still move "
                             f"at {rest:.3g} (relative, 1/s) > {rest_tol:g} after Newton ({sol.message.strip()})")
    rate = np.asarray(sys.dynamics(0.0, x, u), float)
    return x, {names[j]: float(rate[j]) for j in free}
