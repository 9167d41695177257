"""Exact zero-order-hold kernels of :func:`model.simulate`: the discretisation and the vectorised
block recurrence that propagates it (no file, no system objects: arrays in, arrays out)."""

from __future__ import annotations

import numpy as np
import scipy.linalg

__all__ = ["discretise", "expm_balanced", "BLOCK", "BASE"]


def discretise(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation ``(Ad, Bd)`` of ``(A, B)`` for step ``h`` [s]."""
    Ad, phi1 = _phi(A, h)
    return Ad, phi1 @ B


def _phi(A: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """``e^{A h}`` and ``Phi1 = int_0^h e^{A s} ds`` from one block exponential."""
    n = A.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n], M[:n, n:] = A, np.eye(n)
    E = expm_balanced(M * h)
    return E[:n, :n], E[:n, n:]


def expm_balanced(M: np.ndarray) -> np.ndarray:
    """``expm(M)`` computed on a diagonally balanced similar matrix ``D^-1 M D``.

    The model's entries span ten decades (1/La = 1e3, 1/Qnom = 2.8e-6); without balancing, the
    small entries of the exponential (the SOC row) carry the error of the large ones.  The
    similarity is exact (powers of two), so this changes rounding only.
    """
    _, (scale, _) = scipy.linalg.matrix_balance(M, permute=False, separate=True)
    Mb = M * (1.0 / scale)[:, None] * scale[None, :]
    return scipy.linalg.expm(Mb) * scale[:, None] * (1.0 / scale)[None, :]


#: Block length of :func:`_recurrence` and the size below which it runs a plain loop.
BLOCK, BASE = 64, 512


def _recurrence(Ad: np.ndarray, d: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """``x[k+1] = Ad x[k] + d[k]`` for ``k < N`` from ``x[0] = x0``; returns ``x[1:]``, shape ``(N, n)``.

    Block scheme over the exact discrete matrix (no eigen-decomposition, so defective or nearly
    defective eigenvalues are no special case): cut the ``N`` steps into blocks of :data:`BLOCK`;
    the zero-start response within every block is one vectorised recursion of ``BLOCK`` steps
    across all blocks at once; the states at the block starts obey the same recurrence with
    ``Ad^BLOCK`` and the blocks' end responses as the drive, solved recursively in extended
    precision (``np.longdouble``); each block is then filled in with ``Ad^j x_start`` (the powers
    in extended precision).  Rounding: at most ``BLOCK`` float64 additions accumulate in one
    value, the long sums run in extended precision: ~1e-15 relative over 1e6 steps, where a plain
    float64 loop drifts by ~1e-11 in a running sum such as SOC.  Cost ~ N n^2 flops in numpy.
    """
    N, n = d.shape
    if N == 0:
        return np.empty((0, n), d.dtype)
    if N <= BASE:
        A = np.asarray(Ad, np.longdouble)
        dl = np.asarray(d, np.longdouble)
        out = np.empty((N, n), np.longdouble)
        xi = np.asarray(x0, np.longdouble)
        for k in range(N):
            xi = A @ xi + dl[k]
            out[k] = xi
        return out.astype(d.dtype)
    L = BLOCK
    B = -(-N // L)
    P = np.zeros((B * L, n), d.dtype)
    P[:N] = d
    P = P.reshape(B, L, n)
    Ad = np.asarray(Ad)
    for j in range(1, L):
        P[:, j] += _rows_times(P[:, j - 1], Ad)        # zero-start response within each block
    pw = np.empty((L, n, n), np.longdouble)
    pw[0] = Ad
    for j in range(1, L):
        pw[j] = pw[j - 1] @ np.asarray(Ad, np.longdouble)   # Ad^(j+1)
    S = np.empty((B, n), np.longdouble)
    S[0] = x0
    if B > 1:
        S[1:] = _recurrence(pw[-1], P[:-1, -1].astype(np.longdouble), np.asarray(x0, np.longdouble))
    P += np.einsum("jik,bk->bji", pw.astype(d.dtype), S.astype(d.dtype))   # + Ad^(j+1) S[b]
    return P.reshape(B * L, n)[:N]


def _outputs(x: np.ndarray, u: np.ndarray, C: np.ndarray, D: np.ndarray) -> np.ndarray:
    """``y = x C^T + u D^T``; an output that is a state (a unit row of ``C``, no feedthrough) is copied."""
    y = np.empty((x.shape[0], C.shape[0]))
    other = []
    for i in range(C.shape[0]):
        nz = np.flatnonzero(C[i])
        if nz.size == 1 and C[i, nz[0]] == 1.0 and not np.any(D[i]):
            y[:, i] = x[:, nz[0]]
        else:
            other.append(i)
    if other:
        y[:, other] = _rows_times(x, C[other]) + _rows_times(u, D[other])
    return y


def _rows_times(X: np.ndarray, M: np.ndarray) -> np.ndarray:
    """``X @ M.T`` for a tall ``X`` and a small ``M`` by ``einsum`` (one C loop, no BLAS: BLAS threads
    contend on a busy machine and make tall-skinny products up to 10x slower, at random)."""
    return np.einsum("...k,ik->...i", X, M)
