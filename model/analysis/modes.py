"""Eigen-analysis: poles with natural frequency, damping, time constant and a physical label.

The label of a mode comes from its participation factors (Perez-Arriaga et al., 1982):
``p[k, i] = |v[k, i] * w[i, k]|`` normalised over ``k``, with ``v`` the right and ``w`` the left
eigenvectors (``w @ v = I``).  ``p[k, i]`` is the share of state ``k`` in mode ``i``; it does not
depend on the states' units.  Labels by the state that dominates a mode:

    Vc  -> "electrochemical"     ia -> "electrical"
    wm  -> "electromechanical"   SOC -> "energy (SOC)"

and a mode in which both ``ia`` and ``wm`` take at least ``COUPLED_SHARE`` is
"electromechanical" (the drivetrain's complex pair).  Labels are never assigned by position.
The rule and the table's columns are written once (:func:`mode_frame`, :func:`_labels`), for a
batch: :func:`modes` is one system, :func:`sweep_modes` the unified model for every row of a
parameter table (the sets of :func:`sweep_poles`, the same eigenvalues), on the same code path.

The drivetrain pair (:func:`drivetrain_pair`, behind :func:`drivetrain_damping_ratio`) is chosen
by participation too, not by the labels: one rule for every study.  :func:`modal_split` splits an
output's change to the equilibrium exactly into the part of one mode and the rest.

Undefined quantities are left empty (NaN in memory, a blank CSV cell), never set to inf:
a pole at the origin has no time constant and no damping ratio.
"""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd

from .eig import batched_poles, cubic_roots, reduced_eigenvalues  # noqa: F401 (batched_poles, cubic_roots: re-exported)
from ..core.equilibria import equilibrium, integrator_states
from ..core.system import System

__all__ = ["modes", "participation_factors", "pair_damping_ratio", "drivetrain_pair", "drivetrain_damping_ratio",
           "modal_split", "mode_arrays", "mode_frame", "batched_poles", "cubic_roots", "LABELS", "COUPLED_SHARE",
           "ORIGIN_TOL", "REAL_TOL"]

LABELS = {"Vc": "electrochemical", "ia": "electrical", "wm": "electromechanical", "SOC": "energy (SOC)"}
COUPLED_SHARE = 0.25
#: |lambda| below this [1/s] counts as a pole at the origin (an integrator).
ORIGIN_TOL = 1e-12
#: a pole with ``|imag| <= REAL_TOL * |lambda|`` counts as real (one of two real poles, not half a pair).
REAL_TOL = 1e-9


def participation_factors(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues and the participation matrix ``P`` (``P[k, i]``: state k in mode i, columns sum to 1).

    The one computation behind :func:`modes` and :func:`sweep_modes` (:func:`mode_arrays`) on a
    batch of one: the eigenvalues are :func:`batched_poles`'s (unsorted here)."""
    lam, P = mode_arrays(np.asarray(A, dtype=float)[:, :, None])
    return lam[0], P[0]


def modes(sys: System, model: str | None = None) -> pd.DataFrame:
    """One row per eigenvalue of ``sys.A``, sorted from fastest to slowest.

    Columns: ``model, real, imag, natural_freq_rad_s, damping_ratio, time_constant_s, mode,``
    ``dominant_state`` and ``participation_<state>`` for every state.  This is :func:`sweep_modes`'s
    code path on a batch of one (:func:`mode_arrays`, then :func:`mode_frame`, which owns the
    label rule), so a single system and a sweep cannot be labelled differently.
    """
    A = np.asarray(sys.A, dtype=float)
    return mode_frame(*mode_arrays(A[:, :, None]), list(sys.state_labels), model or sys.name)


def mode_arrays(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues ``lam (n, k)`` and participation factors ``P (n, k, k)`` of a batch of matrices in
    batch-last layout ``(k, k, n)``; ``P[s, j, i]`` is the share of state ``j`` in mode ``i`` of set
    ``s`` (each column sums to 1).  Modes in :func:`reduced_eigenvalues`'s order (unsorted).

    Eigenvalues: :func:`sweep_poles`'s, bit for bit (the same :func:`reduced_eigenvalues` on the same
    matrices); ``numpy.linalg.eig`` is used only for the eigenvectors.  So a sweep's poles are the same
    numbers whether asked for with or without labels, real roots are exactly real and complex ones
    exact conjugates (by the cubic's discriminant: one rule, where LAPACK and the closed form could
    otherwise disagree on whether a near-critically damped pair is real), and an integrator's pole is
    exactly 0 by construction, not by rounding.

    Eigenvectors: states whose column is zero in every matrix (integrators such as SOC: they feed
    nothing back) are deflated as for the poles.  Their modes are exact: the right eigenvector of
    the pole 0 of integrator ``j`` is ``e_j`` (``A e_j = 0``), so ``P[j, i] = 1`` and every other state
    0 in that mode; in every other mode the left eigenvector's component ``j`` is 0
    (``(w A)_j = 0 = lambda w_j``), so the integrator's share is 0 there, and the other states'
    shares are those of the reduced block.  The reduced block ``(n, m, m)`` goes to
    ``numpy.linalg.eig`` (right eigenvectors ``V``), the left ones are the rows of ``inv(V)``
    (batched; ``w_i v_i = 1``), ``P = |V * inv(V)^T|`` normalised over the states (Perez-Arriaga).
    Each closed-form eigenvalue takes the eigenvector of the LAPACK eigenvalue it is paired with by
    the assignment that minimises the total distance per set (:func:`_pair_up`; the two agree to
    ~1e-13 relative for separated roots, so this is the nearest one; near a double root the
    eigenvectors are ill-conditioned for any method).
    """
    k, _, n = A.shape
    keep, zero, lam_r = reduced_eigenvalues(A)
    m = len(keep)
    lam = np.zeros((n, k), complex)
    P = np.zeros((n, k, k))
    if m:
        lam[:, :m] = lam_r
        Ar = np.ascontiguousarray(np.moveaxis(A[np.ix_(keep, keep)], -1, 0))        # (n, m, m)
        mu, V = np.linalg.eig(Ar)
        Pr = np.abs(V * np.swapaxes(_batched_inv(V), -1, -2))     # |V[s, j, i] W[s, i, j]|
        Pr = Pr / Pr.sum(axis=1, keepdims=True)
        Pr = np.take_along_axis(Pr, _pair_up(lam_r, mu)[:, None, :], axis=2)
        P[:, np.asarray(keep)[:, None], np.arange(m)[None, :]] = Pr
    for z, j in enumerate(zero):                                  # lam = 0 exactly, e_j
        P[:, j, m + z] = 1.0
    return lam, P


def _batched_inv(V: np.ndarray) -> np.ndarray:
    """``inv`` of a batch; a set whose eigenvectors are exactly dependent (a defective matrix) gets the
    pseudo-inverse instead of failing the whole batch."""
    try:
        return np.linalg.inv(V)
    except np.linalg.LinAlgError:
        out = np.empty_like(V)
        for s, v in enumerate(V):
            try:
                out[s] = np.linalg.inv(v)
            except np.linalg.LinAlgError:
                out[s] = np.linalg.pinv(v)
        return out


def _pair_up(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``perm (n, m)``: ``b[s, perm[s, i]]`` is the partner of ``a[s, i]``, by the assignment that
    minimises ``sum_i |a[s, i] - b[s, perm[s, i]]|`` (every permutation for ``m <= 6``, first on ties)."""
    n, m = a.shape
    D = np.abs(a[:, :, None] - b[:, None, :])
    if m <= 6:
        perms = np.array(list(itertools.permutations(range(m))))
        return perms[np.argmin(D[:, np.arange(m), perms].sum(axis=-1), axis=1)]
    from scipy.optimize import linear_sum_assignment

    return np.array([linear_sum_assignment(d)[1] for d in D]).reshape(n, m)


def mode_frame(lam: np.ndarray, P: np.ndarray, states, name: str, sets: np.ndarray | None = None) -> pd.DataFrame:
    """The table of :func:`modes` for a batch (``lam (n, k)``, ``P (n, k, k)`` from :func:`mode_arrays`):
    ``k`` rows per set, set after set, each set's rows fastest first (conjugates together, positive
    imaginary part first); with ``sets``, a first column ``set``.  Owns the label rule
    (:func:`_labels`) and the definitions of the derived columns."""
    n, k = lam.shape
    wn = np.abs(lam)
    origin = wn < ORIGIN_TOL
    re = np.where(origin, 0.0, lam.real)
    im = np.where(origin, 0.0, lam.imag)
    order = np.lexsort((-im, re), axis=-1)        # fastest first; stable
    lam, wn, origin, re, im = (np.take_along_axis(x, order, axis=1) for x in (lam, wn, origin, re, im))
    P = np.take_along_axis(P, order[:, None, :], axis=2)
    with np.errstate(divide="ignore", invalid="ignore"):
        zeta = np.where(origin, np.nan, -lam.real / wn)
        tau = np.where(origin | (lam.real == 0), np.nan, -1.0 / lam.real)
    mode, dominant = _labels(lam, P, states)
    cols = {} if sets is None else {"set": np.repeat(np.asarray(sets, dtype=np.int64), k)}
    cols.update({
        "model": np.full(n * k, name, dtype=object),
        "real": re.ravel(),
        "imag": im.ravel(),
        "natural_freq_rad_s": np.where(origin, 0.0, wn).ravel(),
        "damping_ratio": zeta.ravel(),
        "time_constant_s": tau.ravel(),
        "mode": mode.ravel(),
        "dominant_state": dominant.ravel(),
    })
    for j, s in enumerate(states):
        cols[f"participation_{s}"] = P[:, j, :].ravel()
    return pd.DataFrame(cols)


def _labels(lam: np.ndarray, P: np.ndarray, states) -> tuple[np.ndarray, np.ndarray]:
    """The label rule of the module docstring, on arrays: ``(mode, dominant_state)``, each ``(n, k)``.

    The dominant state of mode ``i`` is the one with the largest participation (the first in state
    order on a tie); its label is ``LABELS[state]`` (the state's name if it has none); a complex mode
    in which both ``ia`` and ``wm`` take at least ``COUPLED_SHARE`` is ``LABELS["wm"]``."""
    states = list(states)
    dom = np.argmax(P, axis=1)
    dominant = np.array(states, dtype=object)[dom]
    mode = np.array([LABELS.get(s, s) for s in states], dtype=object)[dom]
    if "ia" in states and "wm" in states:
        coupled = ((np.abs(lam.imag) > 0) & (P[:, states.index("ia"), :] >= COUPLED_SHARE)
                   & (P[:, states.index("wm"), :] >= COUPLED_SHARE))
        mode[coupled] = LABELS["wm"]
    return mode, dominant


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


def drivetrain_pair(sys: System | None, table: pd.DataFrame | None = None) -> pd.DataFrame:
    """The drivetrain pair: the two rows of :func:`modes` that are the drivetrain's two modes.

    The one rule (used by :func:`drivetrain_damping_ratio`, hence by the pole-migration and
    drivetrain-comparison studies and by the claims audit): among the dynamic poles
    (``|lambda| > ORIGIN_TOL``), every candidate pair is either two real poles or a complex pole
    with its conjugate (never half a conjugate pair); the pair chosen is the one in which ``ia``
    and ``wm`` take the largest total participation (sum over its two modes of
    ``participation_ia + participation_wm``).  So it is the drivetrain's complex pair, or the two
    real poles it splits into, even where the battery's RC mode mixes into it and the labels of
    :func:`modes` do not single out two drivetrain modes.  Never chosen by pole position.

    ``table`` is ``modes(sys)`` if already computed (its index is kept in the result), e.g. one set's
    rows of :func:`sweep_modes`; ``sys`` may then be ``None``.  Raises ``ValueError`` if the system
    has fewer than two dynamic poles or neither ``ia`` nor ``wm``.
    """
    df = modes(sys) if table is None else table
    name = sys.name if sys is not None else (df["model"].iloc[0] if "model" in df and len(df) else "table")
    d = df[df["natural_freq_rad_s"] > ORIGIN_TOL]
    if "participation_ia" not in d and "participation_wm" not in d:
        raise ValueError(f"{name}: no ia or wm state, so no drivetrain pair")
    share = d.get("participation_ia", 0) + d.get("participation_wm", 0)
    real = [i for i in d.index if abs(d.at[i, "imag"]) <= REAL_TOL * d.at[i, "natural_freq_rad_s"]]
    upper = [i for i in d.index if d.at[i, "imag"] > REAL_TOL * d.at[i, "natural_freq_rad_s"]]
    options = [list(c) for c in itertools.combinations(real, 2)]
    for i in upper:  # a complex pair: the member with positive imaginary part and its conjugate
        conj = min((j for j in d.index if j != i),
                   key=lambda j: abs(complex(d.at[j, "real"], d.at[j, "imag"])
                                     - complex(d.at[i, "real"], -d.at[i, "imag"])))
        options.append([i, conj])
    if not options:
        raise ValueError(f"{name}: expected at least two dynamic poles, found {len(d)}")
    return d.loc[max(options, key=lambda o: float(share[o].sum()))]


def drivetrain_damping_ratio(sys: System | None, table: pd.DataFrame | None = None) -> float:
    """:func:`pair_damping_ratio` of the drivetrain pair (:func:`drivetrain_pair`): < 1 for the
    drivetrain's complex pair, > 1 for the two real poles it splits into (dimensionless); ``nan``
    when ``lambda1 lambda2 <= 0`` (a pole at or right of the origin).  ``table``: as for
    :func:`drivetrain_pair` (``modes(sys)``, or one set of :func:`sweep_modes`)."""
    lam = _poles(drivetrain_pair(sys, table))
    return pair_damping_ratio(lam[0], lam[1])


def modal_split(sys: System, x0: np.ndarray, u: np.ndarray, row: np.ndarray,
                mode: complex) -> tuple[float, float]:
    """``(total, slow)``: the change of the output ``row @ x`` from the state ``x0`` to the
    equilibrium of ``sys`` under the constant input ``u`` (in the output's unit, e.g. V or rad/s),
    and the part of it carried by the mode ``mode`` (the eigenvalue nearest to it [1/s], with its
    conjugate if complex).  ``total - slow`` is the part done by the other modes.

    Exact: ``x(t) - x_eq = sum_i v_i exp(lambda_i t) z_i`` on the states that are not pure
    integrators (:func:`model.core.simulate.integrator_states`, e.g. SOC: they feed nothing back), so
    ``row`` must not read an integrator state (``ValueError``).
    """
    A = np.asarray(sys.A, float)
    row = np.asarray(row, float)
    free = integrator_states(sys)
    if np.any(row[free]):
        raise ValueError(f"{sys.name}: the output row reads a pure integrator state; it has no equilibrium")
    keep = [j for j in range(A.shape[0]) if j not in free]
    x_eq, _ = equilibrium(sys, u)
    lam, V = np.linalg.eig(A[np.ix_(keep, keep)])
    z = np.linalg.solve(V, (np.asarray(x0, float) - x_eq)[keep])
    r = (row[keep] @ V) * z          # output contribution of each mode at t = 0
    i = int(np.argmin(np.abs(lam - mode)))
    slow = {i}
    if abs(lam[i].imag) > REAL_TOL * abs(lam[i]):
        slow.add(int(np.argmin(np.abs(lam - np.conj(lam[i])))))
    return float(-r.sum().real), float(-r[sorted(slow)].sum().real)


def _poles(df: pd.DataFrame) -> np.ndarray:
    return (df["real"] + 1j * df["imag"]).to_numpy()
