"""Eigen-analysis: poles with natural frequency, damping, time constant and a physical label.

The label of a mode comes from its participation factors (Perez-Arriaga et al., 1982):
``p[k, i] = |v[k, i] * w[i, k]|`` normalised over ``k``, with ``v`` the right and ``w`` the left
eigenvectors (``w @ v = I``).  ``p[k, i]`` is the share of state ``k`` in mode ``i``; it does not
depend on the states' units.  Labels by the state that dominates a mode:

    Vc  -> "electrochemical"     ia -> "electrical"
    wm  -> "electromechanical"   SOC -> "energy (SOC)"

and a mode in which both ``ia`` and ``wm`` take at least ``COUPLED_SHARE`` is
"electromechanical" (the drivetrain's complex pair).  Labels are never assigned by position.

The drivetrain pair (:func:`drivetrain_pair`, behind :func:`drivetrain_damping_ratio`) is chosen
by participation too, not by the labels: one rule for every study.  :func:`modal_split` splits an
output's change to the equilibrium exactly into the part of one mode and the rest.

Undefined quantities are left empty (NaN in memory, a blank CSV cell), never set to inf:
a pole at the origin has no time constant and no damping ratio.
"""

from __future__ import annotations

import itertools

import control as ct
import numpy as np
import pandas as pd
import scipy.linalg

from .simulate import equilibrium, integrator_states

__all__ = ["modes", "participation_factors", "pair_damping_ratio", "drivetrain_pair", "drivetrain_damping_ratio",
           "modal_split", "sweep_poles", "batched_poles", "table_values", "unified_batch", "cubic_roots", "SWEEP_COLUMNS", "LABELS", "COUPLED_SHARE", "ORIGIN_TOL",
           "REAL_TOL"]

LABELS = {"Vc": "electrochemical", "ia": "electrical", "wm": "electromechanical", "SOC": "energy (SOC)"}
COUPLED_SHARE = 0.25
#: |lambda| below this [1/s] counts as a pole at the origin (an integrator).
ORIGIN_TOL = 1e-12
#: a pole with ``|imag| <= REAL_TOL * |lambda|`` counts as real (one of two real poles, not half a pair).
REAL_TOL = 1e-9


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


def drivetrain_pair(sys: ct.StateSpace, table: pd.DataFrame | None = None) -> pd.DataFrame:
    """The drivetrain pair: the two rows of :func:`modes` that are the drivetrain's two modes.

    The one rule (used by :func:`drivetrain_damping_ratio`, hence by the pole-migration and
    drivetrain-comparison studies and by the claims audit): among the dynamic poles
    (``|lambda| > ORIGIN_TOL``), every candidate pair is either two real poles or a complex pole
    with its conjugate (never half a conjugate pair); the pair chosen is the one in which ``ia``
    and ``wm`` take the largest total participation (sum over its two modes of
    ``participation_ia + participation_wm``).  So it is the drivetrain's complex pair, or the two
    real poles it splits into, even where the battery's RC mode mixes into it and the labels of
    :func:`modes` do not single out two drivetrain modes.  Never chosen by pole position.

    ``table`` is ``modes(sys)`` if already computed (its index is kept in the result).  Raises
    ``ValueError`` if ``sys`` has fewer than two dynamic poles or neither ``ia`` nor ``wm``.
    """
    df = modes(sys) if table is None else table
    d = df[df["natural_freq_rad_s"] > ORIGIN_TOL]
    if "participation_ia" not in d and "participation_wm" not in d:
        raise ValueError(f"{sys.name}: no ia or wm state, so no drivetrain pair")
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
        raise ValueError(f"{sys.name}: expected at least two dynamic poles, found {len(d)}")
    return d.loc[max(options, key=lambda o: float(share[o].sum()))]


def drivetrain_damping_ratio(sys: ct.StateSpace) -> float:
    """:func:`pair_damping_ratio` of the drivetrain pair (:func:`drivetrain_pair`): < 1 for the
    drivetrain's complex pair, > 1 for the two real poles it splits into (dimensionless); ``nan``
    when ``lambda1 lambda2 <= 0`` (a pole at or right of the origin)."""
    lam = _poles(drivetrain_pair(sys))
    return pair_damping_ratio(lam[0], lam[1])


def modal_split(sys: ct.StateSpace, x0: np.ndarray, u: np.ndarray, row: np.ndarray,
                mode: complex) -> tuple[float, float]:
    """``(total, slow)``: the change of the output ``row @ x`` from the state ``x0`` to the
    equilibrium of ``sys`` under the constant input ``u`` (in the output's unit, e.g. V or rad/s),
    and the part of it carried by the mode ``mode`` (the eigenvalue nearest to it [1/s], with its
    conjugate if complex).  ``total - slow`` is the part done by the other modes.

    Exact: ``x(t) - x_eq = sum_i v_i exp(lambda_i t) z_i`` on the states that are not pure
    integrators (:func:`model.simulate.integrator_states`, e.g. SOC: they feed nothing back), so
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


# ---------------------------------------------------------------------------- batched sweeps
#: The parameters a sweep table may set, one column each (SI units as in :mod:`model.parameters`).
SWEEP_COLUMNS = ("Voc", "Rs", "Rth", "Cth", "Qnom_Ah", "Ra", "La", "Kt", "Kv", "Jeq", "Beq")
#: Parameter sets per chunk of :func:`sweep_poles` (the working arrays of a chunk fit in cache).
SWEEP_CHUNK = 16384


def table_values(table, base=None) -> dict[str, np.ndarray]:
    """``{column: float array}`` for every name of :data:`SWEEP_COLUMNS` from a parameter table
    (a DataFrame or a mapping of equal-length arrays; a missing column takes ``base``'s value,
    default the paper's set), validated by the parameters' rules: an unknown column or a bad value
    raises :class:`model.ParameterError` naming the column, the row and the rule."""
    from .parameters import ParameterError, Parameters, check_value

    base = base or Parameters.paper()
    columns = list(table.keys())
    rules = Parameters.rules()
    for c in columns:
        if c not in SWEEP_COLUMNS:
            import difflib

            close = difflib.get_close_matches(str(c), SWEEP_COLUMNS, n=1)
            raise ParameterError(str(c), None, "not a sweep parameter" + (f"; did you mean '{close[0]}'?" if close
                                                                           else f"; allowed: {list(SWEEP_COLUMNS)}"))
    n = len(table[columns[0]]) if columns else 1
    v = {}
    for k in SWEEP_COLUMNS:
        section, rule = rules[k]
        if k in table:
            arr = np.asarray(table[k], dtype=float).reshape(-1)
            if arr.size != n:
                raise ParameterError(k, None, f"has {arr.size} rows, the table {n}")
            bad = ~np.isfinite(arr) | ((arr <= 0) if rule == "must be > 0" else (arr < 0) if rule == "must be >= 0"
                                       else np.zeros(arr.shape, bool))
            if bad.any():
                i = int(np.argmax(bad))
                check_value(f"{section}.{k} (row {i})", float(arr[i]), rule)   # raises with the rule named
            v[k] = arr
        else:
            v[k] = np.full(n, float(getattr(getattr(base, section), k)))
    return v


def sweep_poles(table, formulation: str = "paper", base=None) -> np.ndarray:
    """Poles of the unified model for every row of ``table``: an ``(n, 4)`` complex array, each row
    sorted by real part, then imaginary part.

    ``table`` (a pandas DataFrame, or a mapping of equal-length arrays) has one column per parameter
    of :data:`SWEEP_COLUMNS`; a missing column takes the value of ``base`` (default: the paper's
    Section 5.3 set, :meth:`model.Parameters.paper`).  Values are validated by the parameters'
    rules first (a bad value raises :class:`model.ParameterError` naming the column, the row and
    the rule).  The poles are those of ``model.unified(p, formulation)`` (the same in both
    formulations): the subsystems' own matrix builders on arrays (:func:`model.subsystems.battery_matrices`,
    :func:`~model.subsystems.drivetrain_matrices`), composed with the unified wiring by
    :func:`model.compose.interconnect_matrices`, then :func:`batched_poles`.
    """
    from .statespace import STATES

    v = table_values(table, base)
    n = v["Rs"].size
    out = np.empty((n, len(STATES)), complex)
    for a in range(0, n, SWEEP_CHUNK):              # chunks: the working arrays stay in cache
        A, _, _, _ = unified_batch({k: x[a:a + SWEEP_CHUNK] for k, x in v.items()}, formulation)
        out[a:a + SWEEP_CHUNK] = _poles_batch_last(A)
    return out


def unified_batch(values, formulation: str = "paper", outputs=()):
    """``(A, B, C, D)`` of the unified model for a batch of parameter sets, batch axis last
    (``A (4, 4, n)``: every entry a contiguous vector over the batch).

    ``values``: ``{column: array}`` of every :data:`SWEEP_COLUMNS` name (:func:`table_values`);
    ``outputs``: names of the unified model's outputs (``"ia"``, ``"wm"``, ``"Vterm"``, ... of
    ``model.unified(p, extended=True)``), the rows of ``C`` and ``D``.  The subsystems' own matrix
    builders on arrays, composed with the unified wiring by :func:`model.compose.interconnect_system`:
    the same equations as ``model.unified``, for many parameter sets at once.
    """
    from types import SimpleNamespace

    from .compose import interconnect_system
    from .statespace import EXTRA_OUTPUT_SIGNALS, STATES, UNIFIED_CONNECTIONS, UNIFIED_INPUTS, UNIFIED_OUTPUTS
    from .subsystems import BATTERY_SIGNALS, DRIVETRAIN_SIGNALS, battery_matrices, drivetrain_matrices

    w = values
    b = SimpleNamespace(Rs=w["Rs"], Rth=w["Rth"], Cth=w["Cth"], Qnom=3600.0 * w["Qnom_Ah"])
    d = SimpleNamespace(Ra=w["Ra"], La=w["La"], Kt=w["Kt"], Kv=w["Kv"], Jeq=w["Jeq"], Beq=w["Beq"])
    parts = [("battery", *BATTERY_SIGNALS, battery_matrices(b, formulation)),
             ("drivetrain", *DRIVETRAIN_SIGNALS, drivetrain_matrices(d))]
    known = dict(UNIFIED_OUTPUTS, **EXTRA_OUTPUT_SIGNALS)
    unknown = [o for o in outputs if o not in known]
    if unknown:
        raise ValueError(f"outputs {unknown}: not outputs of the unified model; have {list(known)}")
    A, B, C, D, _ = interconnect_system(parts, UNIFIED_CONNECTIONS, UNIFIED_INPUTS, {o: known[o] for o in outputs},
                                        STATES, batch_last=True)
    return A, B, C, D


def batched_poles(A: np.ndarray) -> np.ndarray:
    """Eigenvalues of a batch of matrices ``(n, k, k)``, each row sorted by real then imaginary part.

    States whose column is zero in every matrix of the batch (a pure integrator such as SOC: it
    feeds nothing back) contribute an exact 0 and are removed (``det(sI - A) = s det(sI - A_r)``).
    A remaining 3x3 block is solved in closed form: its characteristic polynomial from the trace,
    the principal minors and the determinant, roots by Cardano's formula in complex arithmetic, two
    Newton steps on the polynomial (a step is kept only where it lowers the residual), real roots
    made exactly real and complex ones exact conjugates by the discriminant's sign.  Other sizes
    use ``numpy.linalg.eigvals``.  Agreement with LAPACK's eigenvalues: ~1e-13 relative for
    separated roots (tests/test_modes_frequency.py); a double root is as ill-conditioned here as
    for any method (error ~ sqrt(eps)).
    """
    A = np.asarray(A, float)
    if A.ndim == 2:
        A = A[None]
    return _poles_batch_last(np.moveaxis(A, 0, -1))


def _poles_batch_last(A: np.ndarray) -> np.ndarray:
    """:func:`batched_poles` of ``A`` in batch-last layout ``(k, k, n)`` (each entry a vector over the
    batch, as :func:`model.compose.interconnect_matrices` builds them); returns ``(n, k)``."""
    k, _, n = A.shape
    zero = [j for j in range(k) if not np.any(A[:, j])]
    keep = [j for j in range(k) if j not in zero]
    m = len(keep)
    if m == 3:
        lam = _cubic_eigenvalues([[np.ascontiguousarray(A[i, j]) for j in keep] for i in keep])
    elif m:
        lam = np.linalg.eigvals(np.moveaxis(A[keep][:, keep], -1, 0))
    else:
        lam = np.zeros((n, 0), complex)
    if zero:
        lam = np.concatenate([lam, np.zeros((n, len(zero)), complex)], axis=1)
    return np.sort(lam, axis=1)          # complex sort: by real part, then imaginary part


def _cubic_eigenvalues(R) -> np.ndarray:
    """Eigenvalues of a batch of 3x3 matrices in closed form, in real arithmetic (see :func:`batched_poles`).

    ``R[i][j]`` is entry ``(i, j)`` as a vector over the batch.
    ``det(sI - R) = s^3 + a s^2 + b s + c`` (trace, principal minors, determinant).  With
    ``s = t - a/3``: ``t^3 + p t + q = 0``.  Three real roots (``(q/2)^2 + (p/3)^3 <= 0``): the
    trigonometric form.  One real root: ``u = cbrt(-q/2 - sign(q) sqrt(D))``, ``t = u - p/(3u)``
    (no cancellation), then the conjugate pair from the deflated quadratic.  Every real root gets
    two Newton steps on the cubic (kept only where they lower the residual).
    """
    return cubic_roots(*characteristic_cubic(R))


def characteristic_cubic(R) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(a, b, c)`` of ``det(sI - R) = s^3 + a s^2 + b s + c`` for a batch of 3x3 matrices,
    ``R[i][j]`` the vector of entry ``(i, j)`` (minus the trace, the principal minors, minus the determinant)."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
    a = -(r00 + r11 + r22)
    b = r00 * r11 - r01 * r10 + r00 * r22 - r02 * r20 + r11 * r22 - r12 * r21
    c = -(r00 * (r11 * r22 - r12 * r21) - r01 * (r10 * r22 - r12 * r20) + r02 * (r10 * r21 - r11 * r20))
    return a, b, c


def cubic_roots(a, b, c) -> np.ndarray:
    """Roots ``(n, 3)`` of ``s^3 + a s^2 + b s + c`` for vectors of coefficients, in closed form
    (the method of :func:`_cubic_eigenvalues`); real roots are exactly real, a complex pair exact
    conjugates (columns 1 and 2, imaginary part positive first)."""
    a, b, c = (np.asarray(v, float) for v in (a, b, c))
    p = b - a * a / 3.0
    q = (2.0 / 27.0 * a * a - b / 3.0) * a + c
    hq, tp = q / 2.0, p / 3.0
    D = hq * hq + tp * tp * tp                 # (products: float powers cost a libm call per element)
    three = D <= 0
    n = a.size
    roots = np.empty((n, 3))
    # three real roots
    if three.any():
        pt, qt = p[three], q[three]
        m = 2.0 * np.sqrt(np.maximum(-pt / 3.0, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            arg = np.where(m > 0, 3.0 * qt / (pt * m), 0.0)
        theta = np.arccos(np.clip(arg, -1.0, 1.0)) / 3.0
        k = 2.0 * np.pi / 3.0 * np.arange(3)
        roots[three] = m[:, None] * np.cos(theta[:, None] - k[None, :]) - a[three, None] / 3.0
    # one real root and a conjugate pair
    one = ~three
    if one.any():
        po, qo = p[one], q[one]
        u = np.cbrt(-qo / 2.0 - np.copysign(np.sqrt(D[one]), qo))
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(u != 0, u - po / (3.0 * u), 0.0)
        roots[one, 0] = t - a[one] / 3.0
        roots[one, 1:] = 0.0
    # Newton on the real roots (the pair's placeholders are not used)
    A3, B3, C3 = a[:, None], b[:, None], c[:, None]
    for _ in range(2):
        f = ((roots + A3) * roots + B3) * roots + C3
        df = (3.0 * roots + 2.0 * A3) * roots + B3
        with np.errstate(divide="ignore", invalid="ignore"):
            new = roots - f / df
        fn = ((new + A3) * new + B3) * new + C3
        roots = np.where(np.isfinite(new) & (np.abs(fn) < np.abs(f)), new, roots)
    out = roots.astype(complex)
    if one.any():
        r = roots[one, 0]
        q1 = a[one] + r                       # s^3 + a s^2 + b s + c = (s - r)(s^2 + q1 s + q0)
        q0 = b[one] + r * q1
        re = -q1 / 2.0
        im = np.sqrt(np.maximum(q0 - re * re, 0.0))
        out[one, 1] = re + 1j * im
        out[one, 2] = re - 1j * im
    return out
