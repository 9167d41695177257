"""Composition of *batches* of linear parts in plain numpy: thousands of parameter sets composed at once.

The single-system path is :func:`model.core.compose.compose` (python-control's ``interconnect``);
this is the same algebra on arrays of matrices, for :func:`model.analysis.sweeps.sweep_poles` and the
identification's fast unified model.  The wiring is given as for ``compose``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

__all__ = ["interconnect_matrices", "interconnect_system"]


def _bmm(X: np.ndarray, Y: np.ndarray, xnz: np.ndarray, ynz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Batched product in component-major layout: ``X (r, k, ...)``, ``Y (k, c, ...)`` -> ``(r, c, ...)``,
    with the structural non-zero patterns ``xnz (r, k)``, ``ynz (k, c)`` of the factors; returns the
    product and its pattern.

    One vector operation per structurally non-zero pair of entries (the zero entries of a selection
    matrix or of a block structure are skipped, and found once, not per product): for the small
    matrices of a subsystem and a batch of 1e6 parameter sets this is ~10x faster than numpy's
    stacked ``matmul``."""
    r, k = X.shape[:2]
    c = Y.shape[1]
    batch = np.broadcast_shapes(X.shape[2:], Y.shape[2:])
    out = np.empty((r, c) + batch)
    onz = np.zeros((r, c), bool)
    for i in range(r):
        for j in range(c):
            terms = [q for q in range(k) if xnz[i, q] and ynz[q, j]]
            if not terms:
                out[i, j] = 0.0
                continue
            onz[i, j] = True
            out[i, j] = X[i, terms[0]] * Y[terms[0], j]
            for q in terms[1:]:
                out[i, j] += X[i, q] * Y[q, j]
    return out, onz


def _pattern(X: np.ndarray) -> np.ndarray:
    """Structural non-zero pattern ``(rows, cols)`` of a component-major batch ``X (rows, cols, ...)``."""
    return np.any(X.reshape(X.shape[0], X.shape[1], -1) != 0, axis=2)


def interconnect_matrices(parts, connections: Sequence[tuple[str, str]], inputs: Mapping[str, str],
                          states: Sequence[str] | None = None,
                          batch_last: bool = False) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """``(A, B, state_names)`` of :func:`interconnect_system` (no outputs)."""
    A, B, _, _, order = interconnect_system(parts, connections, inputs, {}, states, batch_last)
    return A, B, order


def interconnect_system(parts, connections: Sequence[tuple[str, str]], inputs: Mapping[str, str],
                        outputs: Mapping[str, str], states: Sequence[str] | None = None,
                        batch_last: bool = False):
    """``(A, B, C, D, state_names)`` of the composition of *batches* of linear parts, in plain numpy.

    ``parts``: ``[(name, states, inputs, outputs, (A, B, C, D))]`` with matrices of shape
    ``(..., rows, cols)`` (a batch of parameter sets, e.g. from :func:`model.core.subsystems.battery_matrices`
    on arrays); ``connections``, ``inputs`` and ``states`` as for :func:`compose`.  The algebra is
    python-control's: ``u_int = K y + E u``, ``y = C x + D u_int``, so
    ``A = A_blk + B_blk M K C_blk`` and ``B = B_blk M E`` with ``M = (I - K D_blk)^-1`` (a finite
    series when there is no algebraic loop).  Used where thousands of parameter sets are composed
    at once (:func:`model.analysis.sweeps.sweep_poles`); :func:`compose` is the single-system path.
    ``outputs`` maps output names to qualified part outputs (``{"Vterm": "battery.Vterm"}``), as
    for :func:`compose`: ``y = C x + D u`` with ``C = (C_blk + D_blk M K C_blk)[rows]`` and
    ``D = (D_blk M E)[rows]``.  Returns ``A (..., n, n)``, ``B (..., n, m)``, ``C (..., p, n)``,
    ``D (..., p, m)``; with ``batch_last``, the batch axes last (``A (n, n, ...)``: the working
    layout, every entry a contiguous vector over the batch).
    """
    names = [p[0] for p in parts]
    # component-major layout (rows, cols, batch...): every entry a contiguous vector over the batch
    mats = [tuple(np.moveaxis(np.asarray(m, float), (-2, -1), (0, 1)) for m in p[4]) for p in parts]
    batch = np.broadcast_shapes(*(m.shape[2:] for ms in mats for m in ms))
    nx = [len(p[1]) for p in parts]
    nu = [len(p[2]) for p in parts]
    ny = [len(p[3]) for p in parts]
    X, U, Y = sum(nx), sum(nu), sum(ny)
    ox, ou, oy = np.cumsum([0] + nx), np.cumsum([0] + nu), np.cumsum([0] + ny)
    Ab = np.zeros((X, X) + batch)
    Bb = np.zeros((X, U) + batch)
    Cb = np.zeros((Y, X) + batch)
    Db = np.zeros((Y, U) + batch)
    for i, (A, B, C, D) in enumerate(mats):
        Ab[ox[i]:ox[i + 1], ox[i]:ox[i + 1]] = A
        Bb[ox[i]:ox[i + 1], ou[i]:ou[i + 1]] = B
        Cb[oy[i]:oy[i + 1], ox[i]:ox[i + 1]] = C
        Db[oy[i]:oy[i + 1], ou[i]:ou[i + 1]] = D

    def idx(q, which):
        part, sig = q.split(".", 1)
        i = names.index(part)
        labels = parts[i][2] if which == "in" else parts[i][3]
        if sig not in labels:
            raise ValueError(f"{q!r}: not an {which}put of {part}")
        return (ou if which == "in" else oy)[i] + list(labels).index(sig)

    K = np.zeros((U, Y) + (1,) * len(batch))
    for dst, src in connections:
        K[idx(dst, "in"), idx(src, "out")] = 1.0
    E = np.zeros((U, len(inputs)) + (1,) * len(batch))
    for j, q in enumerate(inputs.values()):
        E[idx(q, "in"), j] = 1.0
    nzK, nzE, nzA, nzB, nzC, nzD = (_pattern(X) for X in (K, E, Ab, Bb, Cb, Db))
    KD, nzKD = _bmm(K, Db, nzK, nzD)               # (U, U, batch)
    M = np.zeros((U, U) + batch)
    for i in range(U):
        M[i, i] = 1.0
    nzM = np.eye(U, dtype=bool)
    term, nzT = M, nzM
    for _ in range(U + 1):                          # (I - KD)^-1 = I + KD + (KD)^2 + ... (nilpotent: no loop)
        term, nzT = _bmm(term, KD, nzT, nzKD)
        if not nzT.any():
            break
        M = M + term
        nzM = nzM | nzT
    else:
        raise ValueError("the interconnection has an algebraic loop; interconnect_matrices needs none")
    BM, nzBM = _bmm(Bb, M, nzB, nzM)
    KC, nzKC = _bmm(K, Cb, nzK, nzC)
    BMKC, _ = _bmm(BM, KC, nzBM, nzKC)
    A = Ab + BMKC
    B, _ = _bmm(BM, E, nzBM, nzE)
    rows = [idx(q, "out") for q in outputs.values()]
    if rows:
        Cs, Ds, nzCs, nzDs = Cb[rows], Db[rows], nzC[rows], nzD[rows]
        DM, nzDM = _bmm(Ds, M, nzDs, nzM)
        DMKC, _ = _bmm(DM, KC, nzDM, nzKC)
        C = Cs + DMKC
        D, _ = _bmm(DM, E, nzDM, nzE)
    else:
        C, D = np.zeros((0, X) + batch), np.zeros((0, len(inputs)) + batch)
    short = [x for p in parts for x in p[1]]
    labels = [x if short.count(x) == 1 else f"{p[0]}.{x}" for p in parts for x in p[1]]
    order = list(states) if states is not None else labels
    perm = [labels.index(x) for x in order]
    A, B, C = A[perm][:, perm], B[perm], C[:, perm]
    if batch_last:
        return A, B, C, D, order
    last = lambda X: np.moveaxis(X, (0, 1), (-2, -1))   # noqa: E731
    return last(A), last(B), last(C), last(D), order
