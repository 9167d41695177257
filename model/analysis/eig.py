"""Eigenvalues of batches of small matrices: the one eigenvalue computation of :mod:`model.analysis.modes`.

:func:`batched_poles` (batch first) and :func:`poles_batch_last` (batch last, as
:func:`model.core.compose.interconnect_matrices` builds them) deflate the states whose column is zero
in every matrix (pure integrators such as SOC: an exact pole 0) and solve a remaining 3x3 block in
closed form (:func:`characteristic_cubic`, :func:`cubic_roots`); other sizes go to
``numpy.linalg.eigvals``.  :func:`model.analysis.modes.modes`, :func:`model.analysis.sweeps.sweep_poles`,
:func:`model.analysis.sweeps.sweep_modes` and :mod:`model.analysis.ensemble` all call :func:`reduced_eigenvalues`, so a
single system, a sweep and a Monte Carlo batch get the same numbers.
"""

from __future__ import annotations

import numpy as np

__all__ = ["batched_poles", "characteristic_cubic", "cubic_roots"]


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
    return poles_batch_last(np.moveaxis(A, 0, -1))


def poles_batch_last(A: np.ndarray) -> np.ndarray:
    """:func:`batched_poles` of ``A`` in batch-last layout ``(k, k, n)`` (each entry a vector over the
    batch, as :func:`model.core.compose.interconnect_matrices` builds them); returns ``(n, k)``."""
    _, zero, lam = reduced_eigenvalues(A)
    if zero:
        lam = np.concatenate([lam, np.zeros((lam.shape[0], len(zero)), complex)], axis=1)
    return np.sort(lam, axis=1)          # complex sort: by real part, then imaginary part


def reduced_eigenvalues(A: np.ndarray) -> tuple[list[int], list[int], np.ndarray]:
    """``(keep, zero, lam)`` for a batch-last ``A (k, k, n)``: the states whose column is zero in every
    matrix (``zero``: each an exact pole 0), the others (``keep``) and the eigenvalues of the block
    ``A[keep, keep]`` (``(n, len(keep))``, unsorted): the closed-form cubic for a 3x3 block, else
    ``numpy.linalg.eigvals``.  The one eigenvalue computation of :func:`batched_poles`,
    :func:`sweep_poles`, :func:`modes` and :func:`sweep_modes`."""
    k, _, n = A.shape
    zero = [j for j in range(k) if not np.any(A[:, j])]
    keep = [j for j in range(k) if j not in zero]
    m = len(keep)
    if m == 3:
        lam = cubic_eigenvalues([[np.ascontiguousarray(A[i, j]) for j in keep] for i in keep])
    elif m:
        lam = np.linalg.eigvals(np.moveaxis(A[keep][:, keep], -1, 0)).astype(complex)
    else:
        lam = np.zeros((n, 0), complex)
    return keep, zero, lam


def cubic_eigenvalues(R) -> np.ndarray:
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
    (the method of :func:`cubic_eigenvalues`); real roots are exactly real, a complex pair exact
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
