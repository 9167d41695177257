"""Exact zero-order-hold kernels of :func:`model.simulate`: the discretisation and the vectorised
block recurrence that propagates it (no file, no system objects: arrays in, arrays out).

Precision, and the two arithmetics
----------------------------------
:func:`run_blocks` writes every sample as one float64 dot product on top of a block start, so float64
rounding does not accumulate along a run; what needs more than float64 is small: the powers
``Ad^j`` the block matrices are built from (the block starts follow the same recurrence with
``Ad^16``, then ``Ad^256``, ...; a power built by ``j`` float64 products carries ~``j`` eps in the
rows of the modes that do not decay within the run, the RC pair's ``Rth Cth = 200 s`` and the SOC
integrator), the short loop at the bottom of the recursion, and a run's end state.  With those in
plain float64 (``np.float64`` for ``np.longdouble`` in this code), the 1e6-step run of
``benchmarks/simulate.py`` moved by 2.4e-12 (``Vc``) and 1.4e-12 (SOC) of the state's excursion,
12 and 123 ulps of the value.  Two ways to carry them, chosen at each call:

* ``np.longdouble`` where it is the x87 80-bit format (64-bit mantissa, in hardware: x86_64 Linux
  and Intel macOS).  The default there, unchanged: the golden tables and the byte-identical
  reproducibility runs were made with it, and it is the faster for short runs.
* Double-double arithmetic in float64 alone everywhere else: where ``np.longdouble`` is plain
  float64 (Windows, macOS arm64) or software binary128 (aarch64 Linux: precise, but each
  operation a library call), or when forced by the environment variable ``EV_FLOAT64_ONLY=1`` or
  ``model.core.zoh.FLOAT64_ONLY = True`` (the setting, when not ``None``, wins over the variable; both
  are read at every call).  :func:`extended_precision` says which one a call uses.

Double-double (Dekker 1971; Knuth's TwoSum): a value is an unevaluated sum ``hi + lo`` of two
float64, ``|lo| <= ulp(hi) / 2`` (~106 bits).  ``TwoSum`` and ``TwoProd`` (by Dekker's split with
``2^27 + 1``: numpy has no fused multiply-add) give a float64 result and its rounding error exactly,
so a matrix product of inner size ``k`` is good to ~``(k + 2) eps^2`` of the sum of its terms'
magnitudes (away from overflow and underflow: ``|x| < 1e290``, products above 1e-290; the models'
values are far inside).  Rounding ``hi + lo`` to float64 is taking ``hi``, so every entry of the
block matrices is, as with ``np.longdouble``, the float64 nearest its exact value (within an ulp):
both arithmetics run the same recurrence with the same float64 ``Ad``.  Error bound: ``Ad^(16^l)``
comes from the level below by four products, so an error made once is carried, not amplified:
~``N (k + 2) eps^2`` times the largest norm of the powers (~1e-25 at ``N = 1e6``), far below
float64 rounding.  Each sample is then one float64 dot product of ``L m + n + 1`` terms on a block
start that came through ``log16 N`` such products: a few ulps, whatever ``N``.  Powers by doubling
(``T^(j+i) = T^i T^j``: four batched products for 16 powers) of ``T = [[Ad, c, G], [0, 1, 0], [0, 0,
0]]``, which holds ``sum_{k<j} Ad^k c`` and ``Ad^(j-1) G`` beside ``Ad^j``; no loop at the bottom
(a run shorter than a block is one block: a double-double step would cost ~40 numpy calls).

Measured (``tests/test_precision.py``), 1e6 steps of the unified model from SOC = 1 and ``Vc`` near
``Voc`` with a load step, against the exact recurrence in 50-digit decimal arithmetic: every
sample of the states and outputs within 2-3 ulps of its value in both arithmetics (plain float64:
23 ulps of ``Vc``, 379 of ``ia``); the two arithmetics within 1 ulp of ``Vc`` and SOC and 4e-16 of
the excursion of ``ia`` and ``wm``.  Left in both: the block starts' drive ``e_b = [u_b, 1] @ E``
is a float64 product, whose rounding (~eps of ``G u`` a step, before it cancels against ``c`` at an
equilibrium) the non-decaying modes sum: 3e-14 V of ``Vc`` after 1e6 steps, half an ulp of 400 V.
Time: 1.04x the ``np.longdouble`` path at 1e6 steps, +1.5 ms a call for short runs (2.5x at 1e4
steps; ``benchmarks/simulate.py``).

Not chosen: compensated (Kahan) summation of a step-by-step loop (a Python loop of 1e6 steps takes
seconds; the blocked scheme needs the extra precision only in O(log N) small matrix products); the
increment form ``s[k+1] = s[k] + ((Ad - I) s[k] + d[k])`` with ``Ad - I = Phi1 A`` (it would follow
the exact exponential more closely than the rounded ``Ad`` does, but it is another recurrence than
the ``np.longdouble`` path's, so the two could not be checked against each other to rounding
level, and the default output would move).

:func:`running_sum` is the running sum :mod:`model.analysis.energy` integrates power and charge with, under
the same switch: ``np.cumsum`` in ``np.longdouble``, or float64 ``np.cumsum`` plus the running sum
of the exactly computed rounding errors of its additions (TwoSum; they telescope, so it holds
however ``np.cumsum`` associates): within an ulp of the exact sum plus ``N eps^2`` of the sum of
magnitudes (correctly rounded on a 1e6-step test, where plain ``np.cumsum`` is off by hundreds of
ulps); ~1.5x the time of the ``np.longdouble`` cumsum.
"""

from __future__ import annotations

import os

import numpy as np
import scipy.linalg

__all__ = ["discretise", "expm_balanced", "running_sum", "extended_precision", "FLOAT64_ONLY", "RUN_BLOCK",
           "BASE"]

#: Force the double-double (float64-only) arithmetic: ``True`` forces it, ``False`` forbids forcing
#: (``np.longdouble`` where it is x87 extended), ``None`` leaves it to ``EV_FLOAT64_ONLY`` (module docstring).
FLOAT64_ONLY: bool | None = None

#: ``np.longdouble`` is the x87 80-bit extended format (64-bit mantissa, hardware)
_X87_EXTENDED = np.finfo(np.longdouble).nmant == 63


def extended_precision() -> bool:
    """Whether a call now carries its extra precision in ``np.longdouble`` (``True``) or in
    double-double float64 (``False``): the first where ``np.longdouble`` is x87 extended and
    neither :data:`FLOAT64_ONLY` nor ``EV_FLOAT64_ONLY=1`` forces float64."""
    forced = FLOAT64_ONLY
    if forced is None:
        env = os.environ.get("EV_FLOAT64_ONLY", "").strip()
        if env not in ("", "0", "1"):
            raise ValueError(f"EV_FLOAT64_ONLY = {env!r}: must be 1 (float64 only) or 0 (unset: automatic)")
        forced = env == "1"
    return _X87_EXTENDED and not forced


def discretise(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation ``(Ad, Bd)`` of ``(A, B)`` for step ``h`` [s]."""
    Ad, phi1 = phi_matrices(A, h)
    return Ad, phi1 @ B


def phi_matrices(A: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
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

# ----------------------------------------------------------------- double-double arithmetic
# A double-double array is a pair (hi, lo) of float64 arrays, lo None when exactly zero.

_SPLIT = 134217729.0                     # 2^27 + 1: Dekker's split of a float64 into two 26-bit halves


def _two_sum(a, b):
    """``(s, e)`` with ``s = fl(a + b)`` and ``s + e = a + b`` exactly (Knuth)."""
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)


def _fast_two_sum(a, b):
    """:func:`_two_sum` for ``|a| >= |b|`` (or ``a = 0``): the normalised pair."""
    s = a + b
    return s, b - (s - a)


def _split(a):
    c = _SPLIT * a
    hi = c - (c - a)
    return hi, a - hi


def _two_prod(a, b):
    """``(p, e)`` with ``p = fl(a b)`` and ``p + e = a b`` exactly (Dekker; no FMA needed)."""
    p = a * b
    ah, al = _split(a)
    bh, bl = _split(b)
    return p, ((ah * bh - p) + ah * bl + al * bh) + al * bl


def _dd_matmul(a, b):
    """Double-double ``a @ b`` for pairs of shape ``(..., n, k)`` and ``(..., k, m)`` (batch dims
    broadcast): every product split exactly, the sum over ``k`` by a tree of :func:`_two_sum`."""
    ah, al = a
    bh, bl = b
    x, y = ah[..., :, :, None], bh[..., None, :, :]
    p, e = _two_prod(x, y)                                   # (..., n, k, m): every product, exactly
    if bl is not None:
        e = e + x * bl[..., None, :, :]
    if al is not None:
        e = e + al[..., :, :, None] * y
    c = e.sum(axis=-2)
    while p.shape[-2] > 1:                                   # pairwise: ceil(log2 k) vectorised levels
        k = p.shape[-2]
        h = k // 2
        s, t = _two_sum(p[..., :h, :], p[..., h:2 * h, :])
        c = c + t.sum(axis=-2)
        p = s if k == 2 * h else np.concatenate([s, p[..., 2 * h:, :]], axis=-2)
    return _fast_two_sum(p[..., 0, :], c)


def _dd_powers(T, L: int):
    """``T^j`` for ``j = 0 .. L`` in double-double, by doubling: ``T^(j+i) = T^i T^j``, ``i = 1 .. j``."""
    Th, Tl = T
    k = Th.shape[0]
    hi, lo = np.empty((L + 1, k, k)), np.zeros((L + 1, k, k))
    hi[0] = np.eye(k)
    hi[1] = Th
    if Tl is not None:
        lo[1] = Tl
    j = 1
    while j < L:
        i = min(j, L - j)
        hi[j + 1:j + i + 1], lo[j + 1:j + i + 1] = _dd_matmul((hi[1:i + 1], lo[1:i + 1]), (hi[j], lo[j]))
        j += i
    return hi, lo


def running_sum(steps: np.ndarray) -> np.ndarray:
    """``[0, steps[0], steps[0] + steps[1], ...]`` (length ``len(steps) + 1``) to float64 precision
    whatever the length: in ``np.longdouble`` or compensated float64 (module docstring)."""
    steps = np.asarray(steps, float)
    if extended_precision() or steps.size == 0:
        return np.concatenate([[0.0], np.cumsum(steps.astype(np.longdouble)).astype(float)])
    out = np.empty(steps.size + 1)
    out[0] = 0.0
    s, prev = out[1:], out[:-1]
    np.cumsum(steps, out=s)
    with np.errstate(invalid="ignore"):               # inf - inf after an infinite step: handled below
        t, e = _two_sum(prev, steps)
        # (t - s) + e = prev + steps - s exactly (t - s is exact: t and s within a few ulps); these
        # local errors telescope, so s + their running sum is the exact running sum up to rounding
        e += t - s
    if not np.isfinite(e[-1]):
        return out                       # an infinite or NaN step (every later error is NaN): the plain sum
    s += np.cumsum(e, out=e)
    return out


# ----------------------------------------------------------------- the block recurrence

#: Length up to which :func:`recurrence` runs a plain loop in ``np.longdouble``.
BASE = 512


def recurrence(Ad, d: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """``x[k+1] = Ad x[k] + d[k]`` for ``k < N`` from ``x[0] = x0``; returns ``x[1:]``, shape ``(N, n)``.

    ``Ad``: float64 (the arithmetic then chosen by :func:`extended_precision`), ``np.longdouble``,
    or a double-double pair ``(hi, lo)`` (the inner levels of :func:`run_blocks`).  In ``np.longdouble``:
    up to :data:`BASE` steps, a plain loop; longer, the blocked product of :func:`run_blocks` (whose own
    block starts come back here, ``RUN_BLOCK`` times fewer, until the loop takes them).  In
    double-double always :func:`run_blocks`, down to a single block (no loop).  Only the short loop
    accumulates along the run; every other value is one dot product on top of an
    extended-precision start: a few ulps of each value over 1e6 steps (module docstring), where a
    plain float64 loop drifts by ~1e-11 in a running sum such as SOC.
    """
    N, n = d.shape
    if N == 0:
        return np.empty((0, n))
    if not _is_dd(Ad) and N <= BASE:
        A = np.asarray(Ad, np.longdouble)
        dl = np.asarray(d, np.longdouble)
        out = np.empty((N, n), np.longdouble)
        xi = np.asarray(x0, np.longdouble)
        for k in range(N):
            xi = A @ xi + dl[k]
            out[k] = xi
        return out.astype(float)
    eye, zero = np.eye(n), np.zeros(n)
    Z, _ = run_blocks(Ad, eye, zero, eye, np.zeros((n, n)), zero, x0, d, end=False)
    return Z[1:N + 1]


def _is_dd(Ad) -> bool:
    """Whether ``Ad`` is propagated in double-double: a pair, or float64 with that arithmetic chosen."""
    if isinstance(Ad, tuple):
        return True
    if _X87_EXTENDED and np.asarray(Ad).dtype == np.longdouble:
        return False                     # an inner level of the np.longdouble path
    return not extended_precision()


#: Samples per block of :func:`run_blocks`: the product costs ~2 N W (RUN_BLOCK m + n + 1) flops, the
#: block starts N / RUN_BLOCK; 16 measured best on a 1e6-step run of the unified model (8 to 64 tried).
RUN_BLOCK = 16


def run_blocks(Ad, G: np.ndarray, c: np.ndarray, O: np.ndarray, P: np.ndarray, z0: np.ndarray,
         s0: np.ndarray, u: np.ndarray, L: int = RUN_BLOCK, end: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """One run of equal steps: ``s[k+1] = Ad s[k] + G u[k] + c`` from ``s[0] = s0`` for the ``N = len(u)``
    steps, sampled as ``z[k] = O s[k] + P u[k] + z0``.

    Returns ``(Z, s_end)``: ``Z`` has at least ``N + 1`` rows, ``Z[k] = z[k]`` for ``k < N`` and
    ``Z[N] = O s[N] + z0`` (no ``P u[N]`` term: the caller owns the input after the run), and
    ``s_end = s[N]`` (float64, computed without ``z0``, so a deviation keeps its precision; ``None``
    if not ``end``).

    Scheme: cut the samples into blocks of ``L``.  Every sample of block ``b`` is linear in the
    block's inputs, its start state ``S[b] = s[b L]`` and 1, so all samples of all blocks are one
    matrix product ``[u_b, 1, S[b]] @ M`` (BLAS, a single pass that writes the result once), with
    ``M`` built from the powers ``Ad^j``, ``j <= L``, in extended precision.  The block starts obey
    ``S[b+1] = Ad^L S[b] + e_b`` with ``e_b = [u_b, 1] @ E``: the same recurrence ``L`` times shorter
    (:func:`recurrence`, which blocks it again until a short loop or a single block is left).
    No eigen-decomposition: a defective or nearly defective ``Ad`` (a double pole) is no special
    case.  Rounding: each sample is one dot product of ``L m + n + 1`` float64 terms on top of an
    extended-precision block start, so nothing accumulates along the run but the float64 rounding
    of the drive ``e_b`` (a few ulps of each value over 1e6 steps).  The extended precision is
    ``np.longdouble`` or double-double (module docstring), as ``Ad``'s type and
    :func:`extended_precision` say.
    """
    N, m = u.shape
    n, W = (Ad[0] if isinstance(Ad, tuple) else Ad).shape[0], O.shape[0]
    dd = _is_dd(Ad)
    # np.longdouble: a run shorter than a block is one block of its length; double-double keeps
    # the block of L (its last samples see zero inputs), so a short run is one block, no recursion
    L = max(1, L if dd else min(L, N))
    B = N // L + 1                       # sample N lies inside the last block
    full, r = B - 1, N - (B - 1) * L
    M, E, AdL, tail = (_blocks_dd if dd else _blocks_ld)(Ad, G, c, O, P, z0, L)
    K = L * m + 1 + n
    U = np.empty((B, K))
    Uu = U[:, :L * m].reshape(B, L, m)
    Uu[:full] = u[:full * L].reshape(full, L, m)
    Uu[full, :r] = u[full * L:]
    Uu[full, r:] = 0.0
    U[:, L * m] = 1.0
    S = U[:, L * m + 1:]
    S[0] = s0
    if B > 1:
        e = U[:-1, :L * m + 1] @ E
        S[1:] = recurrence(AdL, e, s0)       # Ad^L kept in extended precision
    Z = (U @ M).reshape(B * L, W)
    return Z, (tail(S[-1], r, u[full * L:]) if end else None)


def _blocks_ld(Ad, G, c, O, P, z0, L):
    """:func:`run_blocks`'s block matrices ``M`` and ``E`` (float64), ``Ad^L`` and the end state
    ``(S[B-1], r, inputs after it) -> s[N]``, all computed in ``np.longdouble``."""
    n, m, W = Ad.shape[0], G.shape[1], O.shape[0]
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

    def tail(s, r, u):
        # s[N] = Ad^r S[B-1] + sum_{k<r} Ad^(r-1-k) (G u + c), in extended precision
        u = np.asarray(u, ld)
        return (pw[r] @ np.asarray(s, ld) + cs[r] + np.einsum("knm,km->n", H[:r][::-1], u)).astype(float)

    return M, E, pw[L], tail


def _blocks_dd(Ad, G, c, O, P, z0, L):
    """:func:`_blocks_ld` in double-double (``Ad`` float64 or a pair, the rest float64); ``Ad^L`` a pair.

    The inner levels (``G = O = I``, ``c = z0 = P = 0``) need the powers of ``Ad`` only.  Elsewhere
    the powers of ``T = [[Ad, c, G], [0, 1, 0], [0, 0, 0]]``, ``T^j = [[Ad^j, cs[j], Ad^(j-1) G],
    [0, 1, 0], [0, 0, 0]]`` (``j >= 1``), hold ``cs[j] = sum_{k<j} Ad^k c`` and ``H[j-1] = Ad^(j-1) G``
    beside the powers, and one product ``[O, z0, 0] @ T^j`` gives every entry of ``M``.
    """
    Ah, Al = Ad if isinstance(Ad, tuple) else (np.asarray(Ad, float), None)
    G, c, O, P, z0 = (np.asarray(a, float) for a in (G, c, O, P, z0))
    n, m, W = Ah.shape[0], G.shape[1], O.shape[0]
    eye = np.eye(n)
    inner = (G.shape == O.shape == (n, n) and not (c.any() or z0.any() or P.any())
             and np.array_equal(G, eye) and np.array_equal(O, eye))
    K = L * m + 1 + n
    M, E = np.empty((K, L * W)), np.empty((L * m + 1, n))
    if inner:
        pw = _dd_powers((Ah, Al), L)                         # pw[j] = Ad^j
        cs = (np.zeros((L + 1, n)), np.zeros((L + 1, n)))
        Hp = (pw[0][:L], pw[1][:L])
        OH, OT = pw[0][:L], np.concatenate([pw[0][:L], np.zeros((L, n, 1))], axis=2)
    else:
        k = n + 1 + m
        T, Tl = np.zeros((k, k)), np.zeros((k, k))
        T[:n, :n], T[:n, n], T[n, n], T[:n, n + 1:] = Ah, c, 1.0, G
        if Al is not None:
            Tl[:n, :n] = Al
        th, tl = _dd_powers((T, Tl), L)
        pw, cs = (th[:, :n, :n], tl[:, :n, :n]), (th[:, :n, n], tl[:, :n, n])
        Hp = (th[1:, :n, n + 1:], tl[1:, :n, n + 1:])       # H[k] = Ad^k G, (L, n, m)
        Oz = np.zeros((W, k))
        Oz[:, :n], Oz[:, n] = O, z0
        OTH = _dd_matmul((Oz, None), (th, tl))[0]          # rounded: (L + 1, W, k)
        OT, OH = OTH[:L, :, :n + 1], OTH[1:, :, n + 1:]     # [O Ad^j, O cs[j] + z0], O Ad^j G
    i, j = np.arange(L)[:, None], np.arange(L)[None, :]
    lag = j - 1 - i
    Mu = OH[np.maximum(lag, 0)] * (lag >= 0)[:, :, None, None]
    Mu[np.arange(L), np.arange(L)] += P                      # onto zeros: exact
    M[:L * m] = Mu.transpose(0, 3, 1, 2).reshape(L * m, L * W)
    M[L * m] = OT[:, :, n].reshape(L * W)
    M[L * m + 1:] = OT[:, :, :n].transpose(2, 0, 1).reshape(n, L * W)
    E[:L * m] = Hp[0][::-1].transpose(0, 2, 1).reshape(L * m, n)
    E[L * m] = cs[0][L]

    def tail(s, r, u):
        # s[N] = [Ad^r, cs[r], Ad^(r-1) G, ..., G] @ [S[B-1], 1, u_0, ..., u_(r-1)]: one product
        hi, lo = [pw[0][r], cs[0][r][:, None]], [pw[1][r], cs[1][r][:, None]]
        if r:
            hi.append(Hp[0][:r][::-1].transpose(1, 0, 2).reshape(n, r * m))
            lo.append(Hp[1][:r][::-1].transpose(1, 0, 2).reshape(n, r * m))
        v = np.concatenate([np.asarray(s, float), [1.0], np.asarray(u, float).reshape(r * m)])[:, None]
        return _dd_matmul((np.concatenate(hi, axis=1), np.concatenate(lo, axis=1)), (v, None))[0][:, 0]

    return M, E, (pw[0][L], pw[1][L]), tail
