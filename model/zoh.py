"""Exact zero-order-hold kernels of :func:`model.simulate`: the discretisation and the vectorised
block recurrence that propagates it (no file, no system objects: arrays in, arrays out)."""

from __future__ import annotations

import numpy as np
import scipy.linalg

__all__ = ["discretise", "expm_balanced", "RUN_BLOCK", "BASE"]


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


#: Length up to which :func:`_recurrence` runs a plain loop in extended precision.
BASE = 512


def _recurrence(Ad: np.ndarray, d: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """``x[k+1] = Ad x[k] + d[k]`` for ``k < N`` from ``x[0] = x0``; returns ``x[1:]``, shape ``(N, n)``.

    Up to :data:`BASE` steps, a plain loop in extended precision (``np.longdouble``); longer, the
    blocked product of :func:`_run` (whose own block starts come back here, ``RUN_BLOCK`` times
    fewer, until the loop takes them).  Only that short loop accumulates along the run; every
    other value is one dot product on top of an extended-precision start: ~1e-15 relative over
    1e6 steps, where a plain float64 loop drifts by ~1e-11 in a running sum such as SOC.
    """
    N, n = d.shape
    if N == 0:
        return np.empty((0, n))
    if N <= BASE:
        A = np.asarray(Ad, np.longdouble)
        dl = np.asarray(d, np.longdouble)
        out = np.empty((N, n), np.longdouble)
        xi = np.asarray(x0, np.longdouble)
        for k in range(N):
            xi = A @ xi + dl[k]
            out[k] = xi
        return out.astype(float)
    eye, zero = np.eye(n), np.zeros(n)
    Z, _ = _run(Ad, eye, zero, eye, np.zeros((n, n)), zero, x0, d)
    return Z[1:N + 1]


#: Samples per block of :func:`_run`: the product costs ~2 N W (RUN_BLOCK m + n + 1) flops, the
#: block starts N / RUN_BLOCK; 16 measured best on a 1e6-step run of the unified model (8 to 64 tried).
RUN_BLOCK = 16


def _run(Ad: np.ndarray, G: np.ndarray, c: np.ndarray, O: np.ndarray, P: np.ndarray, z0: np.ndarray,
         s0: np.ndarray, u: np.ndarray, L: int = RUN_BLOCK) -> tuple[np.ndarray, np.ndarray]:
    """One run of equal steps: ``s[k+1] = Ad s[k] + G u[k] + c`` from ``s[0] = s0`` for the ``N = len(u)``
    steps, sampled as ``z[k] = O s[k] + P u[k] + z0``.

    Returns ``(Z, s_end)``: ``Z`` has at least ``N + 1`` rows, ``Z[k] = z[k]`` for ``k < N`` and
    ``Z[N] = O s[N] + z0`` (no ``P u[N]`` term: the caller owns the input after the run), and
    ``s_end = s[N]`` (float64, computed without ``z0``, so a deviation keeps its precision).

    Scheme: cut the samples into blocks of ``L``.  Every sample of block ``b`` is linear in the
    block's inputs, its start state ``S[b] = s[b L]`` and 1, so all samples of all blocks are one
    matrix product ``[u_b, 1, S[b]] @ M`` (BLAS, a single pass that writes the result once), with
    ``M`` built from the powers ``Ad^j``, ``j <= L``, in extended precision.  The block starts obey
    ``S[b+1] = Ad^L S[b] + e_b`` with ``e_b = [u_b, 1] @ E``: the same recurrence ``L`` times shorter
    (:func:`_recurrence`, which blocks it again until a short loop in extended precision is left).  No eigen-decomposition: a defective or nearly
    defective ``Ad`` (a double pole) is no special case.  Rounding: each sample is one dot product
    of ``L m + n + 1`` float64 terms on top of an extended-precision block start, so nothing
    accumulates along the run (~1e-15 relative over 1e6 steps).
    """
    N, m = u.shape
    n, W = Ad.shape[0], O.shape[0]
    L = max(1, min(L, N))
    B = N // L + 1                       # sample N lies inside the last block
    ld = np.longdouble
    Al, Gl, cl, Ol, Pl = (np.asarray(a, ld) for a in (Ad, G, c, O, P))
    pw = np.empty((L + 1, n, n), ld)     # pw[j] = Ad^j
    pw[0] = np.eye(n)
    for j in range(L):
        pw[j + 1] = pw[j] @ Al
    H = pw[:L] @ Gl                      # H[k] = Ad^k G, (L, n, m)
    cs = np.zeros((L + 1, n), ld)        # cs[j] = sum_{k<j} Ad^k c
    cs[1:] = np.cumsum(pw[:L] @ cl, axis=0)
    # M: rows [u_0 .. u_{L-1} (L m), 1, s (n)]; columns (sample j, signal w)
    K = L * m + 1 + n
    i, j = np.arange(L)[:, None], np.arange(L)[None, :]
    lag = j - 1 - i                      # sample j sees input i through Ad^(j-1-i) G, if i < j
    Mu = (Ol @ H)[np.maximum(lag, 0)] * (lag >= 0)[:, :, None, None]     # (i, j, W, m)
    Mu[np.arange(L), np.arange(L)] += Pl                                 # feedthrough P u_j
    M = np.empty((K, L * W))
    M[:L * m] = Mu.transpose(0, 3, 1, 2).reshape(L * m, L * W)
    M[L * m] = (cs[:L] @ Ol.T + np.asarray(z0, ld)).reshape(L * W)
    M[L * m + 1:] = (Ol @ pw[:L]).transpose(2, 0, 1).reshape(n, L * W)
    E = np.empty((L * m + 1, n))         # block end: e_b = [u_b, 1] @ E
    E[:L * m] = H[::-1].transpose(0, 2, 1).reshape(L * m, n)
    E[L * m] = cs[L]
    U = np.empty((B, K))
    Uu = U[:, :L * m].reshape(B, L, m)
    full, r = B - 1, N - (B - 1) * L
    Uu[:full] = u[:full * L].reshape(full, L, m)
    Uu[full, :r] = u[full * L:]
    Uu[full, r:] = 0.0
    U[:, L * m] = 1.0
    S = U[:, L * m + 1:]
    S[0] = s0
    if B > 1:
        e = U[:-1, :L * m + 1] @ E
        S[1:] = _recurrence(pw[L], e, s0)     # Ad^L kept in extended precision
    Z = (U @ M).reshape(B * L, W)
    # s[N] = Ad^r S[B-1] + sum_{k<r} Ad^(r-1-k) (G u + c), in extended precision
    tail = np.asarray(u[full * L:], ld)
    s_end = pw[r] @ np.asarray(S[-1], ld) + cs[r] + np.einsum("knm,km->n", H[:r][::-1], tail)
    return Z, s_end.astype(float)
