"""Power and energy of the unified model, and their balance, computed exactly.

Every power is a quadratic form of ``z = [x; u] = [Vc, ia, wm, SOC, Voc, T_load]``,
``P(t) = z^T Q z``, written here from the *circuit elements* (not from A and B).  Between two
samples ``u`` is constant and ``z`` obeys ``dz/dt = F z`` with ``F = [[A, B], [0, 0]]``, so the
energy over a step, ``z_k^T (int_0^h e^{F^T s} Q e^{F s} ds) z_k``, is exact (Van Loan, 1978).
Stored energies are evaluated at the end points.  The balance

    E_source = E_Rth + E_Rs + E_Ra + E_friction + E_load + E_coupling + dE_Cth + dE_La + dE_Jeq

then holds to rounding *if and only if* A and B are the circuit they claim to be: a physics
check of the matrices, not of a quadrature.

Terms (power, W):
- ``source``: out of the ideal ``Voc`` source.  Paper formulation: ``Voc (Voc - Vc)/Rth`` (the
  source feeds the node through ``Rth``); Thevenin: ``Voc ia``.
- ``Rth``, ``Rs``, ``Ra``: Joule losses; ``friction``: ``Beq wm^2``.
- ``load``: work done against the load torque, ``T_load wm`` (negative in regeneration).
- ``coupling``: ``(Kv - Kt) ia wm``, the back-EMF power minus the electromagnetic torque's
  power.  It is zero for a lossless machine in SI units (``Kt = Kv``); with ``Kt != Kv`` the model
  creates or destroys energy at that rate, so a non-zero term is a modelling error made visible.
- ``battery``: electrical power at the battery terminals, ``Vterm ia`` (positive discharging).
- ``mechanical``: electromagnetic power ``Kt ia wm`` delivered to the shaft.
Stored (J): ``Cth``: ``Cth Vc^2 / 2``; ``La``: ``La ia^2 / 2``; ``Jeq``: ``Jeq wm^2 / 2``.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import scipy.linalg

from .parameters import Parameters
from .simulate import Simulation, expm_balanced
from .statespace import FORMULATIONS, unified_matrices

__all__ = ["power_forms", "storage_forms", "powers", "energies", "energy_balance", "charge_drawn", "BALANCE_SOURCES",
           "BALANCE_SINKS", "STORES"]

# z index
VC, IA, WM, SOC, VOC, TL = range(6)
BALANCE_SOURCES = ("source",)
BALANCE_SINKS = ("Rth", "Rs", "Ra", "friction", "load", "coupling")
STORES = ("Cth", "La", "Jeq")


def _sym(pairs: dict[tuple[int, int], float]) -> np.ndarray:
    """Symmetric 6x6 Q with ``z^T Q z = sum c * z_i * z_j`` over the given pairs."""
    Q = np.zeros((6, 6))
    for (i, j), c in pairs.items():
        Q[i, j] += c / 2
        Q[j, i] += c / 2
    return Q


def power_forms(p: Parameters, formulation: str = "paper") -> dict[str, np.ndarray]:
    """Q matrices of every power term (W) for ``formulation``."""
    if formulation not in FORMULATIONS:
        raise ValueError(f"formulation = {formulation!r}: must be one of {list(FORMULATIONS)}")
    b, d = p.battery, p.drivetrain
    if formulation == "paper":
        # source current (Voc - Vc)/Rth; terminal voltage Vc - Rs ia
        source = _sym({(VOC, VOC): 1 / b.Rth, (VOC, VC): -1 / b.Rth})
        rth = _sym({(VOC, VOC): 1 / b.Rth, (VOC, VC): -2 / b.Rth, (VC, VC): 1 / b.Rth})
        battery = _sym({(VC, IA): 1.0, (IA, IA): -b.Rs})
    else:
        # series circuit: source current ia, RC-pair current through Rth is Vc/Rth
        source = _sym({(VOC, IA): 1.0})
        rth = _sym({(VC, VC): 1 / b.Rth})
        battery = _sym({(VOC, IA): 1.0, (VC, IA): -1.0, (IA, IA): -b.Rs})
    return {
        "source": source,
        "Rth": rth,
        "Rs": _sym({(IA, IA): b.Rs}),
        "Ra": _sym({(IA, IA): d.Ra}),
        "friction": _sym({(WM, WM): d.Beq}),
        "load": _sym({(TL, WM): 1.0}),
        "coupling": _sym({(IA, WM): d.Kv - d.Kt}),
        "battery": battery,
        "mechanical": _sym({(IA, WM): d.Kt}),
    }


def storage_forms(p: Parameters) -> dict[str, np.ndarray]:
    """Q matrices of the stored energies (J)."""
    return {
        "Cth": _sym({(VC, VC): p.battery.Cth / 2}),
        "La": _sym({(IA, IA): p.drivetrain.La / 2}),
        "Jeq": _sym({(WM, WM): p.drivetrain.Jeq / 2}),
    }


def _conditioning(formulation: str) -> np.ndarray:
    """``T`` with ``z' = T z`` well scaled for the quadratic forms.

    In the paper's formulation ``Vc`` sits near ``Voc`` (400 V) and the powers of ``Rth`` and the
    source are differences of ~1e7 W terms; in ``z'`` the first entry is ``Voc - Vc`` instead, so
    no form cancels.  The Thevenin formulation's ``Vc`` is already the small RC-pair voltage.
    """
    T = np.eye(6)
    if formulation == "paper":
        T[VC, VC], T[VC, VOC] = -1.0, 1.0
    return T


def _z(sim: Simulation) -> np.ndarray:
    if sim.states[:4] != ("Vc", "ia", "wm", "SOC") or sim.inputs != ("Voc", "T_load"):
        raise ValueError("energy terms need a simulation of the unified model (states Vc, ia, wm, SOC)")
    return np.hstack([sim.x, sim.u])


def powers(sim: Simulation, p: Parameters, formulation: str) -> pd.DataFrame:
    """Instantaneous power of every term (W) and stored energy (J) at each sample."""
    z = _z(sim)
    out = {"t_s": sim.t}
    for name, Q in power_forms(p, formulation).items():
        out[f"P_{name}_W"] = np.einsum("ki,ij,kj->k", z, Q, z)
    for name, Q in storage_forms(p).items():
        out[f"E_{name}_J"] = np.einsum("ki,ij,kj->k", z, Q, z)
    return pd.DataFrame(out)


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


def energies(sim: Simulation, p: Parameters, formulation: str) -> pd.DataFrame:
    """Cumulative energy of every power term (J) from ``t[0]``, exact for piecewise-constant inputs."""
    A, B = unified_matrices(p, formulation)
    F = np.zeros((6, 6))
    F[:4, :4], F[:4, 4:] = A, B
    T = _conditioning(formulation)
    Ti = np.linalg.inv(T)                    # exact: T is its own inverse
    F = T @ F @ Ti
    z = _z(sim) @ T.T
    h = np.diff(sim.t)
    keys = np.round(h / h.max(), 12)
    uniq, inverse = np.unique(keys, return_inverse=True)
    forms = power_forms(p, formulation)
    out = {"t_s": sim.t}
    for name, Q in forms.items():
        Q = Ti.T @ Q @ Ti
        steps = np.empty(h.size)
        for j, k in enumerate(uniq):
            G = _interval_grams(F, Q, h[np.argmax(keys == k)])
            sel = inverse == j
            steps[sel] = np.einsum("ki,ij,kj->k", z[:-1][sel], G, z[:-1][sel])
        out[f"E_{name}_J"] = _cumsum(steps)
    return pd.DataFrame(out)


def energy_balance(sim: Simulation, p: Parameters, formulation: str) -> dict[str, float]:
    """Every term of the balance over the whole simulation (J), the residual and its relative size.

    ``residual = E_source - sum(sinks) - sum(stored changes)``; ``relative_residual`` divides by
    the largest magnitude among the terms (so a balance of two large equal flows is not judged
    against their small difference).
    """
    e = energies(sim, p, formulation).iloc[-1]
    z = _z(sim)
    terms: dict[str, float] = {name: float(e[f"E_{name}_J"]) for name in BALANCE_SOURCES + BALANCE_SINKS}
    for name, Q in storage_forms(p).items():
        # z1'Qz1 - z0'Qz0 = (z1 - z0)' Q (z1 + z0): no cancellation of two large stored energies
        terms[f"delta_{name}"] = float((z[-1] - z[0]) @ Q @ (z[-1] + z[0]))
    terms["battery"] = float(e["E_battery_J"])
    terms["mechanical"] = float(e["E_mechanical_J"])
    residual = terms["source"] - sum(terms[k] for k in BALANCE_SINKS) - sum(terms[f"delta_{s}"] for s in STORES)
    scale = max(abs(v) for k, v in terms.items() if k not in ("battery", "mechanical"))
    terms["residual"] = residual
    terms["relative_residual"] = residual / scale if scale else 0.0
    return terms


def charge_drawn(sim: Simulation, p: Parameters, formulation: str) -> np.ndarray:
    """Cumulative charge through the battery terminals ``int ia dt`` [C] from ``t[0]``, exact.

    Computed independently of the SOC state: ``int_0^h e^{F s} ds`` from the block exponential
    ``expm([[F, I], [0, 0]] h)``, applied to ``z_k``.  The charge balance
    ``SOC(t) - SOC(0) = -charge(t) / Qnom`` then checks the SOC row of A.
    """
    A, B = unified_matrices(p, formulation)
    F = np.zeros((6, 6))
    F[:4, :4], F[:4, 4:] = A, B
    z = _z(sim)
    h = np.diff(sim.t)
    keys = np.round(h / h.max(), 12)
    uniq, inverse = np.unique(keys, return_inverse=True)
    steps = np.empty(h.size)
    for j, k in enumerate(uniq):
        M = np.zeros((12, 12))
        M[:6, :6], M[:6, 6:] = F, np.eye(6)
        phi1 = expm_balanced(M * h[np.argmax(keys == k)])[:6, 6:]
        sel = inverse == j
        steps[sel] = z[:-1][sel] @ phi1[IA]
    return _cumsum(steps)


def _cumsum(steps: np.ndarray) -> np.ndarray:
    """Running sum from 0 in extended precision (float64 round-off grows with the step count)."""
    return np.concatenate([[0.0], np.cumsum(steps.astype(np.longdouble)).astype(float)])
