"""Open-circuit-voltage curves ``Voc(SOC)`` for the nonlinear battery (:func:`model.nonlinear_battery`).

:class:`OCVCurve` is a table of ``(SOC, volts)`` points of one cell times the number of cells in
series, interpolated by a monotone cubic (Fritsch-Carlson slopes: the curve is C1, passes through
every point and adds no wiggle between them; outside ``[SOC_0, SOC_n]`` it continues along the end
tangents).  It accepts complex SOC, so :func:`model.linearize`'s complex step gives the exact slope
``dVoc/dSOC`` (the coupling that moves the SOC pole off zero); :meth:`OCVCurve.slope` is that
slope in closed form.  The cubic is written once (:func:`_hermite`, and its derivative
:func:`_hermite_slope`), evaluated on arrays by :meth:`OCVCurve.__call__` and at one SOC, in plain
Python arithmetic (a right-hand side's per-call cost), by :meth:`OCVCurve.scalar`.
:meth:`OCVCurve.flat` is a constant curve (``dVoc/dSOC = 0``: the linear model's constant ``Voc``).  Data files and their provenance live in ``data/ocv/`` (read by the
studies, not here: ``model/`` does no file I/O).
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np

from .parameters import ParameterError

__all__ = ["OCVCurve"]


@dataclass(frozen=True, eq=False)
class OCVCurve:
    """``Voc(SOC) = cells_series * cell(SOC)`` [V] from a table of one cell's open-circuit voltage."""

    soc: np.ndarray          # [1], strictly increasing
    volts: np.ndarray        # [V], one cell
    cells_series: int = 1
    name: str = "ocv"

    def __post_init__(self) -> None:
        soc = np.asarray(self.soc, float).reshape(-1)
        v = np.asarray(self.volts, float).reshape(-1)
        if soc.size != v.size or soc.size < 2:
            raise ParameterError(f"{self.name}.soc", soc.size, f"needs >= 2 points and as many volts ({v.size})")
        if not (np.all(np.isfinite(soc)) and np.all(np.isfinite(v))):
            raise ParameterError(f"{self.name}.volts", None, "must be finite")
        bad = np.nonzero(np.diff(soc) <= 0)[0]
        if bad.size:
            i = int(bad[0]) + 1
            raise ParameterError(f"{self.name}.soc (row {i})", float(soc[i]), "must be strictly increasing")
        if not (isinstance(self.cells_series, (int, np.integer)) and self.cells_series >= 1):
            raise ParameterError(f"{self.name}.cells_series", self.cells_series, "must be an integer >= 1")
        object.__setattr__(self, "soc", soc)
        object.__setattr__(self, "volts", v)
        m = _fritsch_carlson(soc, v)
        object.__setattr__(self, "_m", m)
        # the knots as Python floats, for :meth:`scalar`
        object.__setattr__(self, "_knots", ([float(x) for x in soc], [float(x) for x in v], [float(x) for x in m]))

    @classmethod
    def flat(cls, volts: float, name: str = "flat ocv") -> "OCVCurve":
        """A constant open-circuit voltage (the linear model's ``Voc``): slope exactly 0."""
        return cls(np.array([0.0, 1.0]), np.array([float(volts), float(volts)]), 1, name)

    def __call__(self, soc):
        """``Voc`` [V] at ``soc`` (a number or an array; complex values for the complex step)."""
        s = np.asarray(soc)
        k = np.clip(np.searchsorted(self.soc, np.real(s), side="right") - 1, 0, self.soc.size - 2)
        x0, x1 = self.soc[k], self.soc[k + 1]
        h = x1 - x0
        lo, hi = np.real(s) < self.soc[0], np.real(s) > self.soc[-1]
        cubic = _hermite((s - x0) / h, h, self.volts[k], self.volts[k + 1], self._m[k], self._m[k + 1])
        out = np.where(lo, self.volts[0] + (s - self.soc[0]) * self._m[0],
                       np.where(hi, self.volts[-1] + (s - self.soc[-1]) * self._m[-1], cubic))
        out = self.cells_series * out
        return out[()] if np.ndim(out) == 0 else out

    def scalar(self, s):
        """``Voc`` [V] at one SOC ``s`` (a float, or a complex for the complex step): :meth:`__call__`'s
        curve in plain Python arithmetic, several times faster per call than the array path (for a
        right-hand side that evaluates the OCV at every call)."""
        x, y, m = self._knots
        sr = s.real
        if sr < x[0]:
            return self.cells_series * (y[0] + (s - x[0]) * m[0])
        if sr > x[-1]:
            return self.cells_series * (y[-1] + (s - x[-1]) * m[-1])
        k = min(max(bisect.bisect_right(x, sr) - 1, 0), len(x) - 2)
        h = x[k + 1] - x[k]
        return self.cells_series * _hermite((s - x[k]) / h, h, y[k], y[k + 1], m[k], m[k + 1])

    def slope(self, soc):
        """``dVoc/dSOC`` [V] at ``soc`` (real), the derivative of :meth:`__call__`."""
        s = np.asarray(soc, float)
        k = np.clip(np.searchsorted(self.soc, s, side="right") - 1, 0, self.soc.size - 2)
        x0, x1 = self.soc[k], self.soc[k + 1]
        h = x1 - x0
        d = _hermite_slope((s - x0) / h, h, self.volts[k], self.volts[k + 1], self._m[k], self._m[k + 1])
        d = np.where(s < self.soc[0], self._m[0], np.where(s > self.soc[-1], self._m[-1], d))
        out = self.cells_series * d
        return out[()] if np.ndim(out) == 0 else out


def _hermite(t, h, y0, y1, m0, m1):
    """The cubic Hermite segment from ``(y0, m0)`` to ``(y1, m1)`` over a knot interval of width ``h``,
    at ``t = (s - x0) / h``: the one place the interpolant is written (arrays or Python numbers, real
    or complex)."""
    t2 = t * t
    t3 = t2 * t
    return ((2 * t3 - 3 * t2 + 1) * y0 + (t3 - 2 * t2 + t) * h * m0
            + (-2 * t3 + 3 * t2) * y1 + (t3 - t2) * h * m1)


def _hermite_slope(t, h, y0, y1, m0, m1):
    """``d/ds`` of :func:`_hermite` (``t = (s - x0) / h``)."""
    return ((6 * t * t - 6 * t) * y0 + (3 * t * t - 4 * t + 1) * h * m0
            + (-6 * t * t + 6 * t) * y1 + (3 * t * t - 2 * t) * h * m1) / h


def _fritsch_carlson(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Knot slopes of the monotone piecewise-cubic Hermite interpolant (Fritsch and Carlson 1980,
    with the harmonic-mean interior slopes of Fritsch and Butland, as scipy's PchipInterpolator)."""
    h = np.diff(x)
    d = np.diff(y) / h
    m = np.zeros_like(y)
    if x.size == 2:
        m[:] = d[0]
        return m
    w1, w2 = 2 * h[1:] + h[:-1], h[1:] + 2 * h[:-1]
    same = np.sign(d[1:]) * np.sign(d[:-1]) > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        inner = (w1 + w2) / (w1 / d[:-1] + w2 / d[1:])
    m[1:-1] = np.where(same, inner, 0.0)

    def end(h0, h1, d0, d1):
        e = ((2 * h0 + h1) * d0 - h0 * d1) / (h0 + h1)
        if np.sign(e) != np.sign(d0):
            return 0.0
        if np.sign(d0) != np.sign(d1) and abs(e) > abs(3 * d0):
            return 3 * d0
        return e

    m[0] = end(h[0], h[1], d[0], d[1])
    m[-1] = end(h[-1], h[-2], d[-1], d[-2])
    return m
