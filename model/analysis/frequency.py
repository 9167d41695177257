"""Frequency response, DC gain and bandwidth of one channel, correct with the SOC integrator.

python-control 0.10's ``dcgain()`` of any channel of the 4-state model is ``nan`` because
``A`` is singular (the SOC integrator), and ``bandwidth()`` then returns ``inf`` silently.
The integrator is unobservable from ``Vc``, ``ia``, ``wm`` (SOC feeds nothing back), so every
channel except the SOC output has a finite DC gain.  :func:`minimal_channel` removes the
states that a channel structurally cannot see (SOC, from every output but SOC itself), exactly and
without a rank tolerance; the DC gain and bandwidth are computed on that realisation.

Bandwidth = the lowest frequency at which ``|G(j w)|`` falls to ``|G(0)|/sqrt(2)`` exactly
(:data:`BANDWIDTH_LEVEL`; "-3 dB" is this level rounded, -3.0103 dB; the project uses it everywhere),
found by bracketing on a log grid and refining with Brent's method.  A negative DC gain (e.g.
``T_load -> wm``) uses ``|G(0)|``.  A channel whose minimal realisation keeps a pole at the
origin has no DC gain and no bandwidth: :class:`ValueError` says so.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import pandas as pd
import scipy.optimize

from ..core.system import System

__all__ = ["channel", "minimal_channel", "dc_gain", "bandwidth", "frequency_response", "evaluate",
           "BANDWIDTH_LEVEL", "BANDWIDTH_DB", "resonant_peak_db", "PEAK_POINTS_PER_DECADE"]

#: samples per decade of the frequency grid of :func:`resonant_peak_db` (refined at the maximum)
PEAK_POINTS_PER_DECADE = 50

#: The bandwidth's level relative to the DC gain, |G|/|G(0)| = 1/sqrt(2), and the same in dB (-3.0103).
BANDWIDTH_LEVEL = 1.0 / np.sqrt(2.0)
BANDWIDTH_DB = 20.0 * np.log10(BANDWIDTH_LEVEL)


def channel(sys: System, input: str, output: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(A, b, c, d) of the SISO channel ``input -> output`` picked by name."""
    if input not in sys.input_labels:
        raise ValueError(f"input = {input!r}: not an input of {sys.name}; inputs are {sys.input_labels}")
    if output not in sys.output_labels:
        raise ValueError(f"output = {output!r}: not an output of {sys.name}; outputs are {sys.output_labels}")
    j, i = sys.input_labels.index(input), sys.output_labels.index(output)
    A = np.asarray(sys.A, float)
    return A, np.asarray(sys.B, float)[:, [j]], np.asarray(sys.C, float)[[i], :], np.asarray(sys.D, float)[[i]][:, [j]]


def minimal_channel(sys: System, input: str, output: str):
    """Realisation (A, b, c, d) of one channel without its structurally hidden states.

    A state ``j`` is removed when it is exactly unobservable in the simplest way: it feeds no other
    state (``A[:, j] = 0`` off the diagonal and ``A[j, j] = 0``) and not the output (``c[j] = 0``),
    or exactly uncontrollable: nothing drives it (``A[j, :] = 0`` off the diagonal, ``b[j] = 0``).
    Repeated until nothing changes.  This is exact (no rank tolerance): SOC, which feeds nothing
    back, is removed from every channel but its own.  A numerical Krylov/SVD reduction was tried
    and rejected: the RC mode's weak coupling (1/Cth = 1e-4) falls below any sensible rank
    tolerance and was wrongly cut.
    """
    A, b, c, d = channel(sys, input, output)
    keep = list(range(A.shape[0]))
    changed = True
    while changed:
        changed = False
        for j in list(keep):
            others = [k for k in keep if k != j]
            feeds_nothing = not np.any(A[others, j]) and A[j, j] == 0 and c[0, j] == 0
            driven_by_nothing = not np.any(A[j, others]) and b[j, 0] == 0
            if feeds_nothing or driven_by_nothing:
                keep.remove(j)
                changed = True
    ix = np.ix_(keep, keep)
    return A[ix], b[keep], c[:, keep], d


def evaluate(realisation, s: np.ndarray) -> np.ndarray:
    """``G(s) = c (sI - A)^-1 b + d`` at complex points ``s``."""
    A, b, c, d = realisation
    n = A.shape[0]
    s = np.atleast_1d(np.asarray(s, complex))
    if n == 0:
        return np.full(s.shape, d[0, 0], complex)
    out = np.empty(s.shape, complex)
    eye = np.eye(n)
    for k, sk in enumerate(s):
        out[k] = (c @ np.linalg.solve(sk * eye - A, b))[0, 0] + d[0, 0]
    return out


def dc_gain(sys: System, input: str, output: str) -> float:
    """Exact DC gain of a channel; ``ValueError`` if a pole at the origin survives.

    The singularity test runs on the diagonally balanced ``A`` (``scipy.linalg.matrix_balance``, a
    similarity: same eigenvalues): a stiff closed loop (entries ~1e9 beside a ~5e-6 1/s RC pole, e.g.
    ``La = 1 uH`` with ``Cth = 1e7 F``) is full rank but falls below ``matrix_rank``'s tolerance
    unbalanced, which would call a slow pole an integrator."""
    A, b, c, d = minimal_channel(sys, input, output)
    if A.shape[0] and np.linalg.matrix_rank(scipy.linalg.matrix_balance(A, permute=False)[0]) < A.shape[0]:
        raise ValueError(f"{sys.name}: channel {input} -> {output} keeps an integrator; its DC gain is infinite")
    if A.shape[0] == 0:
        return float(d[0, 0])
    return float((d - c @ np.linalg.solve(A, b))[0, 0])


def bandwidth(sys: System, input: str, output: str, drop_db: float = BANDWIDTH_DB,
              omega_max: float = 1e8) -> float:
    """Lowest ``w`` [rad/s] with ``|G(jw)| = |G(0)| * 10**(drop_db/20)`` (default: ``|G(0)|/sqrt(2)``);
    ``nan`` if it never drops."""
    real = minimal_channel(sys, input, output)
    g0 = abs(dc_gain(sys, input, output))
    if g0 == 0:
        raise ValueError(f"{sys.name}: channel {input} -> {output} has zero DC gain; bandwidth is undefined")
    target = g0 * 10 ** (drop_db / 20)
    lam = np.linalg.eigvals(real[0]) if real[0].size else np.array([1.0])
    lo = max(min(abs(lam[abs(lam) > 0]), default=1.0) * 1e-6, 1e-12)
    grid = np.logspace(np.log10(lo), np.log10(omega_max), 2000)
    mag = np.abs(evaluate(real, 1j * grid))
    below = np.nonzero(mag < target)[0]
    if below.size == 0:
        return float("nan")
    k = below[0]
    if k == 0:
        raise ValueError(f"{sys.name}: |G| is already below -3 dB at w = {grid[0]:.3g} rad/s")
    f = lambda lw: abs(evaluate(real, 1j * np.array([10 ** lw]))[0]) - target
    return float(10 ** scipy.optimize.brentq(f, np.log10(grid[k - 1]), np.log10(grid[k]), xtol=1e-14, rtol=1e-14))


def frequency_response(sys: System, input: str, output: str, omega: np.ndarray) -> pd.DataFrame:
    """``omega_rad_s, magnitude, magnitude_db, phase_deg`` of one channel (phase unwrapped)."""
    omega = np.asarray(omega, float)
    g = evaluate(minimal_channel(sys, input, output), 1j * omega)
    mag = np.abs(g)
    return pd.DataFrame({
        "omega_rad_s": omega,
        "magnitude": mag,
        "magnitude_db": 20 * np.log10(mag),
        "phase_deg": np.degrees(np.unwrap(np.angle(g))),
    })


def resonant_peak_db(sys, input: str, output: str) -> tuple[float, float]:
    """``(peak, w_peak)``: the largest ``20 log10(|G(jw)| / |G(0)|)`` [dB] of the channel ``input ->
    output`` over all frequencies, and where [rad/s].  About 0 (or below) for a channel that rolls off
    monotonically; > 0 for a resonance.  Searched on a geometric grid from 1e-2 x the slowest to 1e2 x
    the fastest pole of the minimal channel (:data:`PEAK_POINTS_PER_DECADE` per decade, plus the
    damped frequencies of its complex poles, where a resonance sits), then refined on the exact
    ``|G(jw)|`` between the neighbours of the grid maximum."""
    real = minimal_channel(sys, input, output)
    g0 = abs(dc_gain(sys, input, output))
    lam = np.linalg.eigvals(real[0]) if real[0].size else np.array([1.0])
    mags = np.abs(lam[np.abs(lam) > 0]) if np.any(np.abs(lam) > 0) else np.array([1.0])
    lo, hi = np.log10(mags.min()) - 2, np.log10(mags.max()) + 2
    grid = np.logspace(lo, hi, int(np.ceil((hi - lo) * PEAK_POINTS_PER_DECADE)) + 1)
    grid = np.sort(np.concatenate([grid, np.abs(lam.imag[np.abs(lam.imag) > 0])]))
    mag = np.abs(evaluate(real, 1j * grid))
    k = int(np.argmax(mag))
    if 0 < k < grid.size - 1:
        f = lambda lw: -abs(evaluate(real, 1j * np.array([10 ** lw]))[0])
        res = scipy.optimize.minimize_scalar(f, bounds=(np.log10(grid[k - 1]), np.log10(grid[k + 1])),
                                             method="bounded", options={"xatol": 1e-10})
        if -res.fun > mag[k]:
            return float(20 * np.log10(-res.fun / g0)), float(10 ** res.x)
    return float(20 * np.log10(mag[k] / g0)), float(grid[k])
