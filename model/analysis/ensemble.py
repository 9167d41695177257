"""Batched analyses of the unified model over many parameter sets at once (Monte Carlo, dense sweeps).

For every row of a parameter table (the columns of :data:`model.analysis.sweeps.SWEEP_COLUMNS`, validated by
:func:`model.analysis.sweeps.table_values`), :func:`metrics` gives the quantities a tolerance study needs,
computed in closed form on the batch, with no python-control system per set:

- the poles (``model.sweep_poles``'s closed-form cubic), the electrochemical pole (the slowest
  non-zero one, ``-1/(Rth Cth)`` shifted by the coupling), the drivetrain pair (the other two) with
  its natural frequency ``wn`` and damping ratio ``zeta`` (``s^2 + 2 zeta wn s + wn^2`` through the
  pair: ``zeta < 1`` a complex pair, ``zeta > 1`` two real poles, as
  :func:`model.analysis.modes.pair_damping_ratio` defines it);
- the bandwidths ``Voc -> wm`` and ``T_load -> wm`` at :data:`model.analysis.frequency.BANDWIDTH_LEVEL`
  (the lowest ``w`` with ``|G(jw)| = |G(0)|/sqrt 2``, as :func:`model.bandwidth`);
- a load-torque step from equilibrium (``T_before -> T_after`` at constant ``Voc``): the current
  before, its extreme after the step over the horizon (``peak_current_A``, in the direction of the
  change, as :func:`model.analysis.transient.step_metrics`), the terminal-voltage sag (``Vterm(before) -
  extreme Vterm``) and the speed drop at the horizon end.

Method.  The SOC state feeds nothing back, so every channel to ``ia``, ``wm``, ``Vterm`` is that of
the remaining 3x3 system ``(A, b, c, d)``: ``G(s) = N(s)/D(s) + d`` with ``D(s) = s^3 + a s^2 + b s + c``
and, by Faddeev-LeVerrier, ``adj(sI - A) = s^2 I + s M1 + M2``, ``M1 = A + a I``, ``M2 = A M1 + b I``,
so ``N(s) = (c.b) s^2 + (c.M1 b) s + c.M2 b``.

- Bandwidth: ``|G(jw)|^2 = level^2 |G(0)|^2`` is, in ``x = w^2``, the cubic
  ``|D|^2(x) - k |N|^2(x) = 0`` with ``|D|^2 = (c - a x)^2 + x (b - x)^2``,
  ``|N|^2 = (n0 - n2 x)^2 + n1^2 x`` and ``k = (c / (level n0))^2``; it is negative at ``x = 0``, and
  the bandwidth is the square root of its smallest positive root (``nan`` if none: the gain never
  drops that far).  Only for ``d = 0`` channels (``wm`` has no feedthrough).
- Step response: for distinct poles ``lam_i``, ``dy(t) = dU (G(0) + sum_i r_i e^{lam_i t})`` with the
  residues ``r_i = N(lam_i) / (lam_i D'(lam_i))`` (plus ``d dU`` for ``t > 0``).  The extreme is
  found on a geometric time grid (from ``1e-3 / |fastest pole|`` to the horizon,
  :data:`STEP_GRID` points, plus both ends) and refined by Newton steps on ``dy/dt = 0``.  Where two
  poles nearly coincide (relative separation below :data:`NEAR_DOUBLE`), residues cancel badly;
  those sets are evaluated instead from the exact matrix exponential of ``[[A, B], [0, 0]] t`` on
  a grid eight times finer (:data:`EXPM_GRID`; no refinement; tests bound the difference).

Every value of a set depends on that set alone and the arrays are processed in the order given,
so splitting a table into parts and joining the results gives the same numbers bit for bit only
when each part is processed as the same batch; :mod:`studies.monte_carlo` uses fixed blocks for
that reason.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from .frequency import BANDWIDTH_LEVEL
from .eig import cubic_roots
from .sweeps import table_values, unified_batch
from ..core.parameters import show_value
from ..core.statespace import INPUTS, STATES

__all__ = ["metrics", "METRICS", "STEP_GRID", "NEAR_DOUBLE"]

#: Points of the geometric time grid on which step extremes are searched (then refined).
STEP_GRID = 160
#: Relative pole separation below which a set's step response comes from the matrix exponential,
#: on a grid of ``EXPM_GRID`` points (no refinement: extremes to ~1e-5 relative; such sets are rare).
NEAR_DOUBLE = 1e-6
EXPM_GRID = 8 * STEP_GRID
#: ``{column: (unit, description)}`` of :func:`metrics`, in order.
METRICS = {
    "pole_pair_1_re": ("1/s", "drivetrain pair, first pole (sorted by real, then imaginary part): real part"),
    "pole_pair_1_im": ("rad/s", "drivetrain pair, first pole: imaginary part"),
    "pole_pair_2_re": ("1/s", "drivetrain pair, second pole: real part"),
    "pole_pair_2_im": ("rad/s", "drivetrain pair, second pole: imaginary part"),
    "pole_rc": ("1/s", "electrochemical pole (the slowest non-zero pole; real)"),
    "pair_complex": ("1", "1 if the drivetrain pair is complex (oscillatory), else 0"),
    "pair_wn_rad_s": ("rad/s", "natural frequency of the pair, sqrt(lam1 lam2)"),
    "pair_zeta": ("1", "damping ratio of the pair, -(lam1 + lam2) / (2 wn); > 1 for two real poles"),
    "bw_voc_wm_rad_s": ("rad/s", "bandwidth Voc -> wm at |G(0)|/sqrt 2"),
    "bw_tload_wm_rad_s": ("rad/s", "bandwidth T_load -> wm at |G(0)|/sqrt 2"),
    "initial_current_A": ("A", "ia at the equilibrium before the load step"),
    "peak_current_A": ("A", "extreme of ia after the load step, in the direction of the change"),
    "final_current_A": ("A", "ia at the end of the horizon"),
    "vterm_before_V": ("V", "terminal voltage before the step"),
    "vterm_sag_V": ("V", "Vterm(before) - extreme Vterm after the step"),
    "speed_drop_rad_s": ("rad/s", "wm(before) - wm at the end of the horizon"),
}


def _mat3(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """Batched product of batch-last matrices ``X (r, k, n)``, ``Y (k, c, n)``."""
    return np.einsum("ikn,kjn->ijn", X, Y)


def metrics(table, formulation: str = "paper", base=None, *, T_before: float, T_after: float,
            horizon: float, Voc=None, level: float = BANDWIDTH_LEVEL) -> dict[str, np.ndarray]:
    """:data:`METRICS` for every row of ``table`` (module docstring): ``{column: array (n,)}``.

    The load step goes from ``T_before`` to ``T_after`` [N m] at constant ``Voc`` (default: each
    set's own ``Voc`` column), from the equilibrium under ``T_before``, observed for ``horizon`` [s]
    after the step.  Also returns ``"poles"``: the ``(n, 4)`` sorted poles (as ``sweep_poles``).
    """
    if not (np.isfinite(horizon) and horizon > 0):
        raise ValueError(f"horizon = {show_value(horizon)}: must be finite and > 0")
    if not (0 < level < 1):
        raise ValueError(f"level = {show_value(level)}: must lie in (0, 1)")
    v = table_values(table, base)
    n = v["Rs"].size
    voc = v["Voc"] if Voc is None else np.broadcast_to(np.asarray(Voc, float), (n,))
    A4, B4, C4, D4 = unified_batch(v, formulation, ("ia", "wm", "Vterm"))
    keep = [i for i, s in enumerate(STATES) if s != "SOC"]
    soc = STATES.index("SOC")
    if np.any(A4[:, soc]) or np.any(C4[:, soc]):
        raise ValueError("the SOC state feeds back into the model: the reduced 3-state analysis does not apply")
    A = A4[keep][:, keep]
    B = B4[keep]                                       # (3, 2, n)
    C = C4[:, keep]                                    # (3 outputs, 3, n)
    D = D4                                             # (3 outputs, 2 inputs, n)
    a, b, c = _char(A)
    lam3 = cubic_roots(a, b, c)                       # (n, 3)
    poles = np.sort(np.concatenate([lam3, np.zeros((n, 1))], axis=1), axis=1)
    out: dict[str, np.ndarray] = {"poles": poles}
    out.update(_pair(lam3))
    eye = np.eye(3)[:, :, None]
    M1 = A + a * eye
    M2 = _mat3(A, M1) + b * eye
    num = {}                                           # (output, input) -> (n2, n1, n0, d)
    for io, o in enumerate(("ia", "wm", "Vterm")):
        for ii, i in enumerate(INPUTS):
            cb = C[io]                                 # (3, n)
            bb = B[:, ii]                              # (3, n)
            num[o, i] = (np.einsum("kn,kn->n", cb, bb), np.einsum("kn,kjn,jn->n", cb, M1, bb),
                         np.einsum("kn,kjn,jn->n", cb, M2, bb), D[io, ii])
    out["bw_voc_wm_rad_s"] = _bandwidth(a, b, c, num["wm", "Voc"], level)
    out["bw_tload_wm_rad_s"] = _bandwidth(a, b, c, num["wm", "T_load"], level)

    def dc(o, i):
        n2, n1, n0, d = num[o, i]
        return n0 / c + d

    before = {o: dc(o, "Voc") * voc + dc(o, "T_load") * T_before for o in ("ia", "wm", "Vterm")}
    dT = float(T_after) - float(T_before)
    grid = _grid(lam3, horizon)
    near = _near_double(lam3)
    ext, end = {}, {}
    # (n, k, 3): the modes on the grid, shared by the outputs; in real arithmetic when every pole
    # of the batch is real (3x cheaper; the same values)
    lam_e = lam3.real if not np.any(lam3.imag) else lam3
    E = np.exp(lam_e[:, None, :] * grid[:, :, None])
    for o in ("ia", "wm", "Vterm"):
        ext[o], end[o] = _step_extreme(lam3, a, b, num[o, "T_load"], dT, grid, E, near)
    if near.any():                                     # nearly double poles: the exact exponential instead
        idx = np.nonzero(near)[0]
        for o, io in (("ia", 0), ("wm", 1), ("Vterm", 2)):
            e, f = _step_extreme_expm(A[..., idx], B[:, 1, idx], C[io][:, idx], D[io, 1, idx], dT,
                                      _grid(lam3[idx], horizon, EXPM_GRID))
            ext[o][idx], end[o][idx] = e, f
    out["initial_current_A"] = before["ia"]
    out["peak_current_A"] = before["ia"] + ext["ia"]
    out["final_current_A"] = before["ia"] + end["ia"]
    out["vterm_before_V"] = before["Vterm"]
    out["vterm_sag_V"] = -ext["Vterm"]
    out["speed_drop_rad_s"] = -end["wm"]
    return {k: out[k] for k in ("poles", *METRICS)}


def _char(A: np.ndarray):
    """``(a, b, c)`` of ``det(sI - A)`` for batch-last 3x3 matrices."""
    from .eig import characteristic_cubic

    return characteristic_cubic([[A[i, j] for j in range(3)] for i in range(3)])


def _pair(lam3: np.ndarray) -> dict[str, np.ndarray]:
    """The electrochemical pole (smallest modulus) and the drivetrain pair (the other two)."""
    n = lam3.shape[0]
    rc = np.argmin(np.abs(lam3), axis=1)
    rows = np.arange(n)
    others = np.array([[1, 2], [0, 2], [0, 1]])[rc]
    p1, p2 = lam3[rows, others[:, 0]], lam3[rows, others[:, 1]]
    pair = np.sort(np.stack([p1, p2], axis=1), axis=1)
    prod = (pair[:, 0] * pair[:, 1]).real
    wn = np.sqrt(np.maximum(prod, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        zeta = -(pair[:, 0] + pair[:, 1]).real / (2.0 * wn)
    return {"pole_pair_1_re": pair[:, 0].real, "pole_pair_1_im": pair[:, 0].imag,
            "pole_pair_2_re": pair[:, 1].real, "pole_pair_2_im": pair[:, 1].imag,
            "pole_rc": lam3[rows, rc].real, "pair_complex": (pair[:, 0].imag != 0).astype(float),
            "pair_wn_rad_s": wn, "pair_zeta": zeta}


def _bandwidth(a, b, c, channel, level: float) -> np.ndarray:
    """Smallest positive root of the cubic in ``x = w^2`` (module docstring), square-rooted."""
    n2, n1, n0, d = channel
    if np.any(d != 0):
        raise ValueError("bandwidth: a channel with feedthrough is not handled by the closed form")
    with np.errstate(divide="ignore", invalid="ignore"):
        k = (c / (level * n0)) ** 2
    c2 = a * a - 2.0 * b - k * n2 * n2
    c1 = b * b - 2.0 * a * c - k * (n1 * n1 - 2.0 * n0 * n2)
    c0 = c * c - k * n0 * n0
    roots = cubic_roots(c2, c1, c0)
    real = roots.real
    ok = (roots.imag == 0) & (real > 0)
    x = np.where(ok, real, np.inf).min(axis=1)
    for _ in range(2):                                 # polish on the unscaled cubic (kept if better)
        f = ((x + c2) * x + c1) * x + c0
        df = (3.0 * x + 2.0 * c2) * x + c1
        with np.errstate(divide="ignore", invalid="ignore"):
            new = x - f / df
        fn = ((new + c2) * new + c1) * new + c0
        x = np.where(np.isfinite(new) & (new > 0) & (np.abs(fn) < np.abs(f)), new, x)
    return np.where(np.isfinite(x), np.sqrt(x), np.nan)


def _grid(lam3: np.ndarray, horizon: float, points: int = STEP_GRID) -> np.ndarray:
    """Per set, ``points`` geometric times from ``1e-3 / |fastest pole|`` to ``horizon``, plus 0."""
    fast = np.abs(lam3).max(axis=1)
    t0 = np.minimum(1e-3 / fast, horizon * 1e-6)
    u = np.linspace(0.0, 1.0, points)
    g = t0[:, None] * (horizon / t0[:, None]) ** u[None, :]
    g[:, -1] = horizon
    return np.concatenate([np.zeros((lam3.shape[0], 1)), g], axis=1)


def _near_double(lam3: np.ndarray) -> np.ndarray:
    sep = np.full(lam3.shape[0], np.inf)
    for i, j in ((0, 1), (0, 2), (1, 2)):
        sep = np.minimum(sep, np.abs(lam3[:, i] - lam3[:, j]) / np.maximum(np.abs(lam3[:, i]), np.abs(lam3[:, j])))
    return sep < NEAR_DOUBLE


def _step_extreme(lam3, a, b, channel, dU: float, grid, E, skip):
    """``(extreme of dy after the step in the direction of dy(horizon), dy(horizon))`` by residues;
    ``E = exp(lam t)`` on the grid, ``(n, k, 3)``; the sets in ``skip`` (nearly double poles, done
    by the caller another way) get zero residues instead of infinite ones."""
    n2, n1, n0, d = channel
    lam = lam3
    N = (n2[:, None] * lam + n1[:, None]) * lam + n0[:, None]
    Dp = (3.0 * lam + 2.0 * a[:, None]) * lam + b[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(skip[:, None], 0.0, N / (lam * Dp))   # (n, 3)
        g0 = n0 / (-(lam[:, 0] * lam[:, 1] * lam[:, 2]).real)   # G(0) = n0 / c, c = -lam1 lam2 lam3
    dd = d * dU

    rE = r.real if not np.iscomplexobj(E) else r
    Y = dU * (g0[:, None] + np.matmul(E, rE[:, :, None])[..., 0].real) + dd[:, None]
    Y[:, 0] = 0.0                                      # just after the step: ia, wm, Vc are continuous
    Y[:, 0] += dd
    final = Y[:, -1]
    sgn = np.where(final >= Y[:, 0], 1.0, -1.0)
    k = np.argmax(sgn[:, None] * Y, axis=1)
    rows = np.arange(grid.shape[0])
    best = Y[rows, k]
    inner = (k > 0) & (k < grid.shape[1] - 1)
    if inner.any():
        i = np.nonzero(inner)[0]
        lo, hi = grid[i, k[i] - 1], grid[i, k[i] + 1]
        t = grid[i, k[i]].copy()
        sub = (lam[i], r[i])
        for _ in range(6):
            lam_i, r_i = sub
            e = np.exp(lam_i * t[:, None])
            f1 = dU * (e * lam_i * r_i).sum(axis=1).real
            f2 = dU * (e * lam_i * lam_i * r_i).sum(axis=1).real
            with np.errstate(divide="ignore", invalid="ignore"):
                t = np.clip(t - f1 / f2, lo, hi)
            t = np.where(np.isfinite(t), t, grid[i, k[i]])
        val = dU * (g0[i] + (np.exp(lam[i] * t[:, None]) * r[i]).sum(axis=1).real) + dd[i]
        better = sgn[i] * val > sgn[i] * best[i]
        best[i] = np.where(better, val, best[i])
    return best, final


def _step_extreme_expm(A, bT, c, d, dU: float, grid):
    """The same from ``expm([[A, b], [0, 0]] t)`` on the grid (sets with nearly double poles)."""
    m = A.shape[-1]
    ext, fin = np.empty(m), np.empty(m)
    for s in range(m):
        M = np.zeros((4, 4))
        M[:3, :3], M[:3, 3] = A[..., s], bT[:, s]
        E = scipy.linalg.expm(M[None] * grid[s][:, None, None])      # (k, 4, 4)
        x = E[:, :3, 3] * dU                                            # dx(t)
        yv = x @ c[:, s] + d[s] * dU
        yv[0] = d[s] * dU
        sgn = 1.0 if yv[-1] >= yv[0] else -1.0
        ext[s] = yv[np.argmax(sgn * yv)]
        fin[s] = yv[-1]
    return ext, fin
