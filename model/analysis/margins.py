"""Stability margins of a loop given as a realisation ``L = (A, b, c, d)`` (one input, one output).

:func:`margins`: gain, phase, delay and vector margins by ``control.stability_margins`` on the loop's
exact frequency response; :func:`margins_sweep`: the same by an independent sweep (crossings refined
by Brent's method), the check of the first; :func:`closes_stable`: whether ``1 + L`` closes stable.
Used by :mod:`model.control` (the loop cut at the plant input); the method and its choices are in
``docs/control.md``.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np
import scipy.optimize

from .frequency import evaluate

__all__ = ["POINTS_PER_DECADE", "loop_response", "frequency_grid", "closes_stable", "margins", "margins_sweep"]


#: samples per decade of the frequency grid of :func:`margins` and :func:`margins_sweep`
POINTS_PER_DECADE = 30


def loop_response(L, omega: np.ndarray) -> np.ndarray:
    """``L(jw) = c (jw I - A)^-1 b + d`` on the grid ``omega`` (one batched solve; exact)."""
    A, b, c, d = (np.asarray(m, float) for m in L)
    s = 1j * np.asarray(omega, float)
    n = A.shape[0]
    if n == 0:
        return np.full(s.shape, d[0, 0], complex)
    M = s[:, None, None] * np.eye(n) - A
    x = np.linalg.solve(M, np.broadcast_to(b.astype(complex), (s.size, n, 1)))
    return (c @ x)[:, 0, 0] + d[0, 0]


def frequency_grid(L, points_per_decade: int = POINTS_PER_DECADE) -> np.ndarray:
    """A log grid [rad/s] from 1e-3 x the slowest to 1e3 x the fastest non-zero pole of ``L``."""
    lam = np.abs(np.linalg.eigvals(L[0])) if L[0].size else np.array([1.0])
    lam = lam[lam > 1e-9] if np.any(lam > 1e-9) else np.array([1.0])
    lo, hi = np.log10(lam.min()) - 3, np.log10(lam.max()) + 3
    return np.logspace(lo, hi, int(np.ceil((hi - lo) * points_per_decade)) + 1)


def closes_stable(L) -> bool:
    """Whether unit negative feedback around ``L = (A, b, c, d)`` is stable: every eigenvalue of
    ``A - b c / (1 + d)`` (the closed-loop poles ``L`` can see) in the open left half-plane."""
    A, b, c, d = (np.asarray(m, float) for m in L)
    if A.shape[0] == 0:
        return abs(1.0 + d[0, 0]) > 0
    if 1.0 + d[0, 0] == 0:
        return False
    return bool(np.all(np.linalg.eigvals(A - b @ c / (1.0 + d[0, 0])).real < 0))


def _summary(gm, pm, wpc, wgc, sm, stable: bool = True) -> dict:
    gm, pm, wpc, wgc = (np.atleast_1d(np.asarray(v, float)) for v in (gm, pm, wpc, wgc))
    ok = np.isfinite(gm) & (gm > 0)
    gm, wpc = gm[ok], wpc[ok]
    pm = (pm + 180.0) % 360.0 - 180.0                     # wrapped to [-180, 180): the angle from -1
    gdb = np.abs(20 * np.log10(gm))
    out = {"gain_margin_db": float(np.min(gdb)) if gm.size else math.inf,
           "gain_margin": float(gm[np.argmin(gdb)]) if gm.size else math.inf,
           "gain_margin_signed_db": float(20 * np.log10(gm[np.argmin(gdb)])) if gm.size else math.inf,
           "phase_crossover_rad_s": float(wpc[np.argmin(gdb)]) if gm.size else math.nan,
           "phase_margin_deg": float(pm[np.argmin(np.abs(pm))]) if pm.size else math.inf,
           "gain_crossover_rad_s": float(wgc[np.argmin(np.abs(pm))]) if pm.size else math.nan,
           "gain_crossovers": int(pm.size),
           "phase_crossings": int(gm.size),
           # an unstable closed loop tolerates no delay: 0 (the formula would give the delay to the *next* crossing)
           "delay_margin_s": (0.0 if not stable else
                              float(np.min(np.radians(np.mod(pm, 360.0)) / wgc)) if pm.size else math.inf),
           "stability_margin": float(np.min(sm))}
    return out


def margins(L, omega: np.ndarray | None = None) -> dict:
    """Margins of the loop ``L = (A, b, c, d)`` by ``control.stability_margins(returnall=True)`` on its
    exact frequency response (``(mag, phase, omega)`` on :func:`frequency_grid`; python-control
    interpolates it, ``FRD(smooth=True)``).

    ``gain_margin`` the factor, of all the phase crossovers the nearest to 1 in dB (``< 1``: a gain
    *reduction* that destabilises a conditionally stable loop; ``inf``: no phase crossover),
    ``gain_margin_db`` its ``|20 log10|`` (the distance in dB to the nearest destabilising gain change,
    whichever its direction: the size the claims audit compares), ``gain_margin_signed_db`` its signed
    ``20 log10`` (``> 0``: a gain-increase margin, ``< 0``: a gain-reduction margin, e.g. 0.206 is
    -13.7 dB; ``inf`` without a phase crossover; ``docs/control.md``); ``phase_margin_deg`` the smallest over the gain crossovers;
    ``delay_margin_s`` min over the gain crossovers of ``PM / w_gc`` (the phase margin in [0, 360)
    deg), 0 when the loop closes unstable (:func:`closes_stable`); ``stability_margin`` ``min |1 + L(jw)|`` (vector margin) over the grid and the limit
    ``w -> inf`` (``|1 + d|``: 1 for a strictly proper loop).

    The polynomial method (``stability_margins`` on the system itself converts it to a transfer
    function) was tried and rejected: on these loops, whose poles span 1e-3 to 1e4 rad/s, it found
    phase crossings the exact response does not have and vector margins above 1."""
    omega = frequency_grid(L) if omega is None else omega
    Lw = loop_response(L, omega)
    gm, pm, sm, wpc, wgc, wms = ct.stability_margins((np.abs(Lw), np.degrees(np.angle(Lw)), omega), returnall=True)
    # the vector margin from the exact grid response: python-control's FRD value (its smoothed
    # interpolation) came out above 1 here, which no strictly proper loop can have
    return _summary(gm, pm, wpc, wgc, min(float(np.min(np.abs(1.0 + Lw))), abs(1.0 + L[3][0, 0])), closes_stable(L))


def margins_sweep(L, omega: np.ndarray | None = None) -> dict:
    """The margins of :func:`margins` found independently of python-control: the crossings of
    ``|L(jw)| = 1`` and of ``Im L(jw) = 0`` (with ``Re L < 0``) bracketed on the grid and refined by
    Brent's method on the exact response; ``stability_margin`` the grid minimum of ``|1 + L|``
    refined by a bounded scalar minimisation."""
    omega = frequency_grid(L) if omega is None else omega

    def at(w):
        return evaluate(L, 1j * np.array([w]))[0]

    Lw = evaluate(L, 1j * omega)
    lw = np.log10(omega)
    wgc = [10 ** scipy.optimize.brentq(lambda x: abs(at(10 ** x)) - 1.0, lw[j], lw[j + 1], xtol=1e-13)
           for j in np.nonzero(np.diff(np.sign(np.abs(Lw) - 1.0)))[0]]
    pm = [np.degrees(np.angle(at(w))) + 180.0 for w in wgc]
    wpc = [10 ** scipy.optimize.brentq(lambda x: at(10 ** x).imag, lw[j], lw[j + 1], xtol=1e-13)
           for j in np.nonzero(np.diff(np.sign(Lw.imag)))[0]]
    wpc = [w for w in wpc if at(w).real < 0]
    gm = [1.0 / abs(at(w)) for w in wpc]
    k = int(np.argmin(np.abs(1.0 + Lw)))
    sm = float(np.abs(1.0 + Lw[k]))
    if 0 < k < omega.size - 1:
        res = scipy.optimize.minimize_scalar(lambda x: abs(1.0 + at(10 ** x)), bounds=(lw[k - 1], lw[k + 1]),
                                             method="bounded", options={"xatol": 1e-12})
        sm = min(sm, float(res.fun))
    return _summary(gm, pm, wpc, wgc, min(sm, abs(1.0 + L[3][0, 0])), closes_stable(L))
