"""Eigen-analysis: poles with natural frequency, damping, time constant and a physical label.

The label of a mode comes from its participation factors (Perez-Arriaga et al., 1982):
``p[k, i] = |v[k, i] * w[i, k]|`` normalised over ``k``, with ``v`` the right and ``w`` the left
eigenvectors (``w @ v = I``).  ``p[k, i]`` is the share of state ``k`` in mode ``i``; it does not
depend on the states' units.  Labels by the state that dominates a mode:

    Vc  -> "electrochemical"     ia -> "electrical"
    wm  -> "electromechanical"   SOC -> "energy (SOC)"

and a mode in which both ``ia`` and ``wm`` take at least ``COUPLED_SHARE`` is
"electromechanical" (the drivetrain's complex pair).  Labels are never assigned by position.

Undefined quantities are left empty (NaN in memory, a blank CSV cell), never set to inf:
a pole at the origin has no time constant and no damping ratio.
"""

from __future__ import annotations

import control as ct
import numpy as np
import pandas as pd
import scipy.linalg

__all__ = ["modes", "participation_factors", "pair_damping_ratio", "drivetrain_damping_ratio", "LABELS", "COUPLED_SHARE"]

LABELS = {"Vc": "electrochemical", "ia": "electrical", "wm": "electromechanical", "SOC": "energy (SOC)"}
COUPLED_SHARE = 0.25
#: |lambda| below this [1/s] counts as a pole at the origin (an integrator).
ORIGIN_TOL = 1e-12


def participation_factors(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues and the participation matrix ``P`` (``P[k, i]``: state k in mode i, columns sum to 1)."""
    lam, W, V = scipy.linalg.eig(A, left=True, right=True)
    # scipy returns left eigenvectors as columns of W with W^H A = lam W^H; scale so W^H V = I.
    WH = W.conj().T
    scale = np.diag(WH @ V)
    WH = WH / scale[:, None]
    P = np.abs(V * WH.T)
    P = P / P.sum(axis=0, keepdims=True)
    return lam, P


def modes(sys: ct.StateSpace, model: str | None = None) -> pd.DataFrame:
    """One row per eigenvalue of ``sys.A``, sorted from fastest to slowest.

    Columns: ``model, real, imag, natural_freq_rad_s, damping_ratio, time_constant_s, mode,``
    ``dominant_state`` and ``participation_<state>`` for every state.
    """
    A = np.asarray(sys.A, dtype=float)
    states = list(sys.state_labels)
    lam, P = participation_factors(A)
    rows = []
    for i, l in enumerate(lam):
        share = dict(zip(states, P[:, i]))
        dominant = max(share, key=share.get)
        label = LABELS.get(dominant, dominant)
        if abs(l.imag) > 0 and share.get("ia", 0) >= COUPLED_SHARE and share.get("wm", 0) >= COUPLED_SHARE:
            label = LABELS["wm"]
        wn = abs(l)
        at_origin = wn < ORIGIN_TOL
        rows.append({
            "model": model or sys.name,
            "real": 0.0 if at_origin else float(l.real),
            "imag": 0.0 if at_origin else float(l.imag),
            "natural_freq_rad_s": 0.0 if at_origin else float(wn),
            "damping_ratio": np.nan if at_origin else float(-l.real / wn),
            "time_constant_s": np.nan if at_origin or l.real == 0 else float(-1.0 / l.real),
            "mode": label,
            "dominant_state": dominant,
            **{f"participation_{s}": float(share[s]) for s in states},
        })
    df = pd.DataFrame(rows)
    # fastest first; conjugates together, positive imaginary part first
    order = np.lexsort((-df["imag"].to_numpy(), df["real"].to_numpy()))
    return df.iloc[order].reset_index(drop=True)


def pair_damping_ratio(lam1: complex, lam2: complex) -> float:
    """Damping ratio of the second-order factor ``(s - lam1)(s - lam2) = s^2 + 2 zeta wn s + wn^2``.

    ``zeta = -(lam1 + lam2) / (2 sqrt(lam1 lam2))``: for a complex pair the usual damping ratio
    (< 1); for two real poles > 1 (overdamped), growing as they split apart.  The per-pole
    ``damping_ratio`` of :func:`modes` is 1 for every real pole and cannot show that.
    """
    prod = (lam1 * lam2).real
    if prod <= 0:
        return float("nan")
    return float(-(lam1 + lam2).real / (2.0 * np.sqrt(prod)))


def drivetrain_damping_ratio(sys: ct.StateSpace) -> float:
    """:func:`pair_damping_ratio` of the drivetrain pair: the two modes labelled electrical or
    electromechanical (the drivetrain's complex pair, or the two real poles it splits into)."""
    m = modes(sys)
    lam = (m["real"] + 1j * m["imag"])[m["mode"].isin([LABELS["ia"], LABELS["wm"]])].to_numpy()
    if lam.size != 2:
        raise ValueError(f"{sys.name}: expected two drivetrain modes, found {lam.size}")
    return pair_damping_ratio(lam[0], lam[1])
