"""Batched sweeps over parameter tables: the poles and mode tables of thousands of unified models at
once (closed-form eigenvalues, the subsystems' matrix builders on arrays, the batched composition of
:mod:`model.core.interconnect`); :mod:`.modes` is the one-system path they agree with."""

from __future__ import annotations

import numpy as np
import pandas as pd

from .eig import poles_batch_last
from .modes import mode_arrays, mode_frame

__all__ = ["SWEEP_COLUMNS", "SWEEP_CHUNK", "table_values", "sweep_poles", "sweep_modes", "unified_batch"]


#: The parameters a sweep table may set, one column each (SI units as in :mod:`model.core.parameters`).
SWEEP_COLUMNS = ("Voc", "Rs", "Rth", "Cth", "Qnom_Ah", "Ra", "La", "Kt", "Kv", "Jeq", "Beq")
#: Parameter sets per chunk of :func:`sweep_poles` (the working arrays of a chunk fit in cache).
SWEEP_CHUNK = 16384


def table_values(table, base=None) -> dict[str, np.ndarray]:
    """``{column: float array}`` for every name of :data:`SWEEP_COLUMNS` from a parameter table
    (a DataFrame or a mapping of equal-length arrays; a missing column takes ``base``'s value,
    default the paper's set), validated by the parameters' rules: an unknown column or a bad value
    raises :class:`model.ParameterError` naming the column, the row and the rule."""
    from ..core.parameters import ParameterError, Parameters, check_value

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
    formulations): the subsystems' own matrix builders on arrays (:func:`model.core.subsystems.battery_matrices`,
    :func:`~model.core.subsystems.drivetrain_matrices`), composed with the unified wiring by
    :func:`model.core.compose.interconnect_matrices`, then :func:`batched_poles`.
    """
    from ..core.statespace import STATES

    v = table_values(table, base)
    n = v["Rs"].size
    out = np.empty((n, len(STATES)), complex)
    for a in range(0, n, SWEEP_CHUNK):              # chunks: the working arrays stay in cache
        A, _, _, _ = unified_batch({k: x[a:a + SWEEP_CHUNK] for k, x in v.items()}, formulation)
        out[a:a + SWEEP_CHUNK] = poles_batch_last(A)
    return out


def sweep_modes(table, formulation: str = "paper", base=None) -> pd.DataFrame:
    """:func:`modes` of the unified model for every row of ``table``, batched: one DataFrame with the
    columns of ``model.analysis.modes(model.unified(p, formulation))`` and, first, ``set`` (the row's position
    in ``table``, 0 to n - 1; ``table.iloc[set]`` is its parameter set), four rows per set, set after
    set, each set's rows in :func:`modes`'s order (fastest first).

    ``table``, ``base``, the defaults and the validation are those of :func:`sweep_poles`
    (:func:`table_values`: a bad value raises :class:`model.ParameterError` naming the column, the
    row and the rule).  The matrices are built as there (:func:`unified_batch`, the same chunks), and
    :func:`modes`'s own code path runs on each chunk (:func:`mode_arrays`: the eigenvalues are
    :func:`sweep_poles`'s bit for bit, eigenvectors by batched ``numpy.linalg.eig``, left ones by
    batched inverse; :func:`mode_frame`: the label rule and the derived columns).  So every set's
    rows equal ``model.analysis.modes`` of that set to rounding (``model.unified``'s python-control
    interconnection and :func:`unified_batch` form the same A by different sums, ~1 ulp apart) and
    carry the same labels.
    """
    from ..core.statespace import STATES

    v = table_values(table, base)
    n = v["Rs"].size
    lam = np.empty((n, len(STATES)), complex)
    P = np.empty((n, len(STATES), len(STATES)))
    for a in range(0, n, SWEEP_CHUNK):              # the chunks of sweep_poles: the same matrices
        A, _, _, _ = unified_batch({k: x[a:a + SWEEP_CHUNK] for k, x in v.items()}, formulation)
        lam[a:a + SWEEP_CHUNK], P[a:a + SWEEP_CHUNK] = mode_arrays(A)
    # the name model.unified(p, formulation) gives its system (model.core.statespace.unified)
    return mode_frame(lam, P, STATES, f"unified_{formulation}", sets=np.arange(n))


def unified_batch(values, formulation: str = "paper", outputs=()):
    """``(A, B, C, D)`` of the unified model for a batch of parameter sets, batch axis last
    (``A (4, 4, n)``: every entry a contiguous vector over the batch).

    ``values``: ``{column: array}`` of every :data:`SWEEP_COLUMNS` name (:func:`table_values`);
    ``outputs``: names of the unified model's outputs (``"ia"``, ``"wm"``, ``"Vterm"``, ... of
    ``model.unified(p, extended=True)``), the rows of ``C`` and ``D``.  The subsystems' own matrix
    builders on arrays, composed with the unified wiring by :func:`model.core.compose.interconnect_system`:
    the same equations as ``model.unified``, for many parameter sets at once.
    """
    from types import SimpleNamespace

    from ..core.interconnect import interconnect_system
    from ..core.statespace import EXTRA_OUTPUT_SIGNALS, STATES, UNIFIED_CONNECTIONS, UNIFIED_INPUTS, UNIFIED_OUTPUTS
    from ..core.subsystems import BATTERY_SIGNALS, DRIVETRAIN_SIGNALS, battery_matrices, drivetrain_matrices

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
