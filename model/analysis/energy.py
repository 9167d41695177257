"""Power, energy and the energy balance of any system whose subsystems declare their energy, exactly for LTI.

Each subsystem declares its power flows and stored energies where its equations are
(:mod:`model.core.subsystems`, format in :mod:`model.core.physics`); this module only evaluates them.
Terms of the unified model (power W, energy J; names as in the tables):

- ``source``: out of the ideal ``Voc`` source.  Paper formulation: ``Voc (Voc - Vc)/Rth`` (the
  source feeds the node through ``Rth``); Thevenin: ``Voc ia``.
- ``Rth``, ``Rs``, ``Ra``: Joule losses; ``friction``: ``Beq wm^2``.
- ``load``: work done against the load torque, ``T_load wm`` (negative in regeneration).
- ``coupling``: ``(Kv - Kt) ia wm``, the back-EMF power minus the electromagnetic torque's
  power.  It is zero for a lossless machine in SI units (``Kt = Kv``); with ``Kt != Kv`` the model
  creates or destroys energy at that rate, so a non-zero term is a modelling error made visible.
- ``battery``: electrical power at the battery terminals, ``Vterm ia`` (positive discharging);
  the drivetrain's side of the same port (``Va ia``) is not repeated.
- ``mechanical``: electromagnetic power ``Kt ia wm`` delivered to the shaft (reported only).
Stored (J): ``Cth``: ``Cth Vc^2 / 2``; ``La``: ``La ia^2 / 2``; ``Jeq``: ``Jeq wm^2 / 2``.
The balance

    E_source = E_Rth + E_Rs + E_Ra + E_friction + E_load + E_coupling + dE_Cth + dE_La + dE_Jeq

is ``sum(sources) = sum(sinks) + sum(stored changes)`` over the declarations.

Linear systems: every signal is a linear function of ``z = [x; u]`` (the composition's
``signal_rows``), so every power is a quadratic form ``P = z^T Q z``.  Between two samples ``u`` is
constant and ``dz/dt = F z`` with ``F = [[A, B], [0, 0]]``, so the energy over a step,
``z_k^T (int_0^h e^{F^T s} Q e^{F s} ds) z_k``, is exact (Van Loan, 1978), computed in coordinates
where no form cancels (the declared ``conditioning``: the paper's ``Voc - Vc`` instead of ``Vc``).
The balance then holds to rounding *if and only if* A and B are the circuit the subsystems
declare: a physics check of the matrices, not of a quadrature (residual ~1e-12 relative).

Nonlinear systems: the same declarations on the sampled signals, integrated by the trapezoidal
rule on each sample interval with that interval's held input (both end values use ``u[k]``, so an
input jump is not smeared).  Accuracy: the rule's error, ``-h^3/12 P''`` per interval, i.e.
second order in the sample step (halving ``dt`` divides it by ~4), plus the integrator's error
(``rtol``); the balance residual measures both.

Functions take a :class:`model.Simulation` (its ``system`` carries the declarations); the older
form ``f(sim, p, formulation)`` evaluates the unified model's declarations at ``p``.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..core.parameters import Parameters
from ..core.physics import Physics
from ..core.simulate import Simulation, is_linear
from ..core.zoh import expm_balanced, running_sum
from ..core.statespace import FORMULATIONS, INPUTS, STATES, unified, unified_matrices

__all__ = ["power_forms", "storage_forms", "powers", "energies", "energy_balance", "charge_drawn", "BALANCE_SOURCES",
           "BALANCE_SINKS", "STORES", "terms"]

# the unified model's terms (for code that names them)
BALANCE_SOURCES = ("source",)
BALANCE_SINKS = ("Rth", "Rs", "Ra", "friction", "load", "coupling")
STORES = ("Cth", "La", "Jeq")


# ---------------------------------------------------------------------------- declarations
def _resolve(sim_or_sys, p: Parameters | None, formulation: str | None):
    """``(system with declarations, (A, B) or None)``: the simulation's own system, or the unified
    model at ``p`` (old form; its dynamics from :func:`model.core.statespace.unified_matrices`)."""
    if p is not None or formulation is not None:
        formulation = formulation or "paper"
        if formulation not in FORMULATIONS:
            raise ValueError(f"formulation = {formulation!r}: must be one of {list(FORMULATIONS)}")
        if isinstance(sim_or_sys, Simulation) and (sim_or_sys.states != STATES or sim_or_sys.inputs != INPUTS):
            raise ValueError("energy terms at (p, formulation) need a simulation of the unified model "
                             f"(states {STATES}, inputs {INPUTS}); got states {sim_or_sys.states}")
        return unified(p, formulation, extended=True), unified_matrices(p, formulation)
    sys = sim_or_sys.system if isinstance(sim_or_sys, Simulation) else sim_or_sys
    if "operating_point" in getattr(sys, "info", {}):
        raise ValueError(f"{sys.name!r}: a linearisation (its signals are deviations from an operating point, so "
                         "its declared power terms are not the physical powers); take the energy balance of the "
                         "nonlinear system")
    ph = getattr(sys, "physics", None)
    if ph is None or not (ph.terms or ph.stores):
        raise ValueError(f"{getattr(sys, 'name', sys)!r}: declares no energy terms (build it from model.core.subsystems "
                         "with model.core.compose, or pass (p, formulation) for the unified model)")
    return sys, None


def _system(sys_or_p, formulation: str | None):
    """A system with declarations: ``sys_or_p`` itself, or the unified model at the parameters ``sys_or_p``."""
    if isinstance(sys_or_p, Parameters):
        return _resolve(None, sys_or_p, formulation)[0]
    return _resolve(sys_or_p, None, None)[0]


def _rows(sys) -> dict[str, np.ndarray]:
    """``signal -> row`` with ``signal = row @ [x; u]`` for a linear system (composed, or a single subsystem)."""
    rows = getattr(sys, "signal_rows", None)
    if rows is not None:
        return rows
    n, m = sys.nstates, sys.ninputs
    A, B, C, D = (np.asarray(M, float) for M in (sys.A, sys.B, sys.C, sys.D))
    out = {}
    for j, name in enumerate(sys.state_labels):
        out[name] = np.eye(n + m)[j]
    for j, name in enumerate(sys.input_labels):
        out[name] = np.eye(n + m)[n + j]
    for i, name in enumerate(sys.output_labels):
        out[name] = np.concatenate([C[i], D[i]])
    return out


def terms(sys) -> tuple[list[str], list[str], dict[str, int]]:
    """``(table terms, stores, balance sign per term)``: sources, then sinks, then reported terms; the
    inward side of an internal port (it equals the outward side it is connected to) is left out."""
    ph: Physics = sys.physics
    roles = ph.balance_roles()
    shown = [k for k in ph.terms if roles[k] == +1] + [k for k in ph.terms if roles[k] == -1]
    shown += [k for k in ph.terms if roles[k] == 0
              and not (ph.terms[k].role == "port" and ph.terms[k].direction < 0)]
    return shown, list(ph.stores), roles


def _quadratic(form, rows, size) -> np.ndarray:
    Q = np.zeros((size, size))
    for (a, b), c in form.items():
        for name in (a, b):
            if name not in rows:
                raise ValueError(f"energy term uses signal {name!r}, which the system does not have")
        M = c * np.outer(rows[a], rows[b])
        Q += 0.5 * (M + M.T)
    return Q


def power_forms(sys_or_p, formulation: str | None = None) -> dict[str, np.ndarray]:
    """``{term: Q}`` with ``P = z^T Q z`` [W], ``z = [x; u]``, for a linear system with declarations
    (or, given ``(p, formulation)``, the unified model)."""
    sys = _system(sys_or_p, formulation)
    rows, size = _rows(sys), sys.nstates + sys.ninputs
    shown, _, _ = terms(sys)
    return {k: _quadratic(sys.physics.terms[k].form, rows, size) for k in shown}


def storage_forms(sys_or_p, formulation: str | None = None) -> dict[str, np.ndarray]:
    """``{store: Q}`` with ``E = z^T Q z`` [J] (stored energies)."""
    sys = _system(sys_or_p, formulation)
    rows, size = _rows(sys), sys.nstates + sys.ninputs
    return {k: _quadratic(f, rows, size) for k, f in sys.physics.stores.items()}


def _conditioning(sys) -> np.ndarray:
    """``T`` with ``z' = T z`` well scaled for the quadratic forms: for each declared ``(state, input)``
    pair the state is replaced by ``input - state``.  In the paper's formulation ``Vc`` sits near
    ``Voc`` (400 V) and the powers of ``Rth`` and the source are differences of ~1e7 W terms; in
    ``z'`` the entry is ``Voc - Vc`` instead, so no form cancels."""
    n, m = sys.nstates, sys.ninputs
    rows = _rows(sys)
    T = np.eye(n + m)
    for state, inp in sys.physics.conditioning:
        rs, ri = rows.get(state), rows.get(inp)
        if rs is None or ri is None:
            continue
        i, j = int(np.argmax(np.abs(rs))), int(np.argmax(np.abs(ri)))
        unit = lambda r, k: r[k] == 1.0 and np.count_nonzero(r) == 1
        if i < n <= j and unit(rs, i) and unit(ri, j):
            T[i, i], T[i, j] = -1.0, 1.0
    return T


# ---------------------------------------------------------------------------- evaluation
def _signal_values(sim: Simulation, sys, names, held: bool = False) -> dict[str, np.ndarray]:
    """Signals at the samples (nonlinear systems, one probe call per sample); ``held``: at ``t[k+1]``
    with the input ``u[k]`` (the left limit under the zero-order hold)."""
    if held:
        samples = zip(sim.t[1:], sim.x[1:], sim.u[:-1])
    else:
        samples = zip(sim.t, sim.x, sim.u)
    vals = [sys.probe(tk, xk, uk) for tk, xk, uk in samples]
    return {q: np.array([v[q] for v in vals], dtype=float) for q in names}


def _form_values(form, vals) -> np.ndarray:
    return sum(c * vals[a] * vals[b] for (a, b), c in form.items())


def _form_names(sys) -> list[str]:
    ph = sys.physics
    return sorted({s for t in ph.terms.values() for pair in t.form for s in pair}
                  | {s for f in ph.stores.values() for pair in f for s in pair})


def powers(sim: Simulation, p: Parameters | None = None, formulation: str | None = None) -> pd.DataFrame:
    """Instantaneous power of every term ``P_<term>_W`` and stored energy ``E_<store>_J`` at each sample."""
    sys, _ = _resolve(sim, p, formulation)
    out = {"t_s": sim.t}
    if is_linear(sys):
        z = np.hstack([sim.x, sim.u])
        for name, Q in power_forms(sys).items():
            out[f"P_{name}_W"] = _quad(z, Q)
        for name, Q in storage_forms(sys).items():
            out[f"E_{name}_J"] = _quad(z, Q)
        return pd.DataFrame(out)
    vals = _signal_values(sim, sys, _form_names(sys))
    shown, _, _ = terms(sys)
    for name in shown:
        out[f"P_{name}_W"] = _form_values(sys.physics.terms[name].form, vals)
    for name, f in sys.physics.stores.items():
        out[f"E_{name}_J"] = _form_values(f, vals)
    return pd.DataFrame(out)


def _steps(h: np.ndarray):
    """``[(j, step, selection)]`` per distinct step (to 1e-12 relative); selection None: all steps."""
    keys = np.round(h / h.max(), 12)
    uniq, inverse = np.unique(keys, return_inverse=True)
    if uniq.size == 1:
        return [(0, h[0], None)]
    return [(j, h[np.argmax(keys == k)], inverse == j) for j, k in enumerate(uniq)]


def _quad(z: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """``z_k^T Q z_k`` for every row (two BLAS-free passes)."""
    return np.einsum("ki,ki->k", np.einsum("kj,ij->ki", z, Q), z)


def _F(sys, AB) -> np.ndarray:
    n, m = sys.nstates, sys.ninputs
    A, B = AB if AB is not None else (np.asarray(sys.A, float), np.asarray(sys.B, float))
    F = np.zeros((n + m, n + m))
    F[:n, :n], F[:n, n:] = A, B
    return F


def _interval_grams(F: np.ndarray, Q: np.ndarray, h: float) -> np.ndarray:
    """``G(h) = int_0^h e^{F^T s} Q e^{F s} ds`` (Van Loan's block exponential), safe for long steps.

    The block ``expm([[-F^T, Q], [0, F]] h)`` contains ``e^{-F^T h}``, which grows like
    ``e^{|lambda_max| h}`` (e^82 for a 1 s step here) and cancels the result away.  So it is
    evaluated on a short step ``h0 = h / 2^k`` with ``||F h0|| <= 0.5`` and doubled ``k`` times
    with ``G(2s) = G(s) + e^{F^T s} G(s) e^{F s}`` (exact).
    """
    n = F.shape[0]
    norm = float(np.linalg.norm(F, 1)) * h
    k = max(0, int(np.ceil(np.log2(norm / 0.5)))) if norm > 0.5 else 0
    h0 = h / 2 ** k
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n], M[:n, n:], M[n:, n:] = -F.T, Q, F
    E = expm_balanced(M * h0)
    phi = E[n:, n:]
    G = phi.T @ E[:n, n:]
    for _ in range(k):
        G = G + phi.T @ G @ phi
        phi = phi @ phi
    return 0.5 * (G + G.T)


def energies(sim: Simulation, p: Parameters | None = None, formulation: str | None = None) -> pd.DataFrame:
    """Cumulative energy of every power term ``E_<term>_J`` from ``t[0]``: exact for LTI with
    piecewise-constant inputs, trapezoidal with held inputs for nonlinear systems (module docstring)."""
    sys, AB = _resolve(sim, p, formulation)
    out = {"t_s": sim.t}
    h = np.diff(sim.t)
    if not is_linear(sys):
        names = _form_names(sys)
        left, right = _signal_values(sim, sys, names), _signal_values(sim, sys, names, held=True)
        for name in terms(sys)[0]:
            form = sys.physics.terms[name].form
            lv = _form_values(form, {q: v[:-1] for q, v in left.items()})
            out[f"E_{name}_J"] = _cumsum(0.5 * h * (lv + _form_values(form, right)))
        return pd.DataFrame(out)
    F = _F(sys, AB)
    T = _conditioning(sys)
    Ti = np.linalg.inv(T)                    # exact: T is its own inverse
    F = T @ F @ Ti
    z = np.hstack([sim.x, sim.u]) @ T.T
    steps_by_h = _steps(h)
    zs = [(z[:-1][sel] if sel is not None else z[:-1], sel) for _, _, sel in steps_by_h]
    for name, Q in power_forms(sys).items():
        Q = Ti.T @ Q @ Ti
        steps = np.empty(h.size)
        for (_, hj, _), (zk, sel) in zip(steps_by_h, zs):
            G = _interval_grams(F, Q, hj)
            if sel is None:
                steps[:] = _quad(zk, G)
            else:
                steps[sel] = _quad(zk, G)
        out[f"E_{name}_J"] = _cumsum(steps)
    return pd.DataFrame(out)


def energy_balance(sim: Simulation, p: Parameters | None = None, formulation: str | None = None) -> dict[str, float]:
    """Every term of the balance over the whole simulation (J), the residual and its relative size.

    Keys: the balanced terms (sources, sinks), ``delta_<store>``, the reported terms (ports,
    ``mechanical``), ``residual = sum(sources) - sum(sinks) - sum(stored changes)`` and
    ``relative_residual`` (divided by the largest magnitude among the balanced terms, so a balance
    of two large equal flows is not judged against their small difference).
    """
    sys, _ = _resolve(sim, p, formulation)
    e = energies(sim, p, formulation).iloc[-1]
    shown, stores, roles = terms(sys)
    out: dict[str, float] = {k: float(e[f"E_{k}_J"]) for k in shown if roles[k] != 0}
    if is_linear(sys):
        z = np.hstack([sim.x, sim.u])
        for name, Q in storage_forms(sys).items():
            # z1'Qz1 - z0'Qz0 = (z1 - z0)' Q (z1 + z0): no cancellation of two large stored energies
            out[f"delta_{name}"] = float((z[-1] - z[0]) @ Q @ (z[-1] + z[0]))
    else:
        ends = [sys.probe(sim.t[k], sim.x[k], sim.u[k]) for k in (0, -1)]
        vals = {q: np.array([e[q] for e in ends], dtype=float) for q in _form_names(sys)}
        for name, f in sys.physics.stores.items():
            v = _form_values(f, vals)
            out[f"delta_{name}"] = float(v[1] - v[0])
    for k in shown:
        if roles[k] == 0:
            out[k] = float(e[f"E_{k}_J"])
    balanced = [k for k in shown if roles[k] != 0] + [f"delta_{s}" for s in stores]
    residual = sum(roles[k] * out[k] for k in shown if roles[k] != 0) - sum(out[f"delta_{s}"] for s in stores)
    scale = max(abs(out[k]) for k in balanced) if balanced else 0.0
    out["residual"] = residual
    out["relative_residual"] = residual / scale if scale else 0.0
    return out


def charge_drawn(sim: Simulation, p: Parameters | None = None, formulation: str | None = None) -> np.ndarray:
    """Cumulative charge through the battery terminals ``int iL dt`` [C] from ``t[0]`` (the declared
    ``charge`` current), exact for LTI.

    Computed independently of the SOC state: ``int_0^h e^{F s} ds`` from the block exponential
    ``expm([[F, I], [0, 0]] h)``, applied to ``z_k``.  The charge balance
    ``SOC(t) - SOC(0) = -charge(t) / Qnom`` then checks the SOC row of A.  Nonlinear systems:
    trapezoidal rule with held inputs, as :func:`energies`.
    """
    sys, AB = _resolve(sim, p, formulation)
    if sys.physics.charge is None:
        raise ValueError(f"{sys.name}: declares no battery current (no charge balance)")
    current = sys.physics.charge[0]
    h = np.diff(sim.t)
    if not is_linear(sys):
        left = _signal_values(sim, sys, [current])[current][:-1]
        right = _signal_values(sim, sys, [current], held=True)[current]
        return _cumsum(0.5 * h * (left + right))
    F = _F(sys, AB)
    k = F.shape[0]
    r = _rows(sys)[current]
    z = np.hstack([sim.x, sim.u])
    steps = np.empty(h.size)
    for _, hj, sel in _steps(h):
        M = np.zeros((2 * k, 2 * k))
        M[:k, :k], M[:k, k:] = F, np.eye(k)
        phi1 = expm_balanced(M * hj)[:k, k:]
        zk = z[:-1] if sel is None else z[:-1][sel]
        vals = np.einsum("ki,i->k", zk, r @ phi1)
        if sel is None:
            steps[:] = vals
        else:
            steps[sel] = vals
    return _cumsum(steps)


def capacity(sim_or_sys) -> float:
    """The declared battery capacity ``Qnom`` [C] of a system (or a simulation's system)."""
    sys, _ = _resolve(sim_or_sys, None, None)
    return float(sys.physics.charge[1])


def _cumsum(steps: np.ndarray) -> np.ndarray:
    """Running sum from 0 in extended precision (float64 round-off grows with the step count):
    ``np.longdouble`` or compensated float64, as :func:`model.core.zoh.running_sum` chooses."""
    return running_sum(steps)
