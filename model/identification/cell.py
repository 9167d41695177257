"""An n-RC equivalent-circuit cell driven by its current: simulated exactly under zero-order hold, and fitted.

The cell is the series Thevenin battery with ``n`` RC pairs of
:func:`model.core.subsystems.battery_rc_matrices` (``"thevenin"`` formulation; its one-pair case is
:func:`model.core.subsystems.battery`), built from those matrices, with the open-circuit voltage a
function of SOC (SI units: V, A, Ohm, F, s, C)::

    C_j dv_j/dt = i - v_j / R_j              j = 1 .. n   (v_j: voltage across pair j)
    dSOC/dt     = -i / Qnom                                (i positive discharging, Qnom [C])
    Vterm       = OCV(SOC) - sum_j v_j - Rs i

With ``n = 1`` (``R_1 = Rth``, ``C_1 = Cth``, ``v_1 = Vc``) these are the equations of
:func:`model.core.subsystems.battery` / :func:`model.core.subsystems.nonlinear_battery`.

**Exact zero-order hold.**  The pairs' block of ``A`` is diagonal, ``lambda_j = A[j, j] = -1/(R_j C_j)``,
with ``g_j = B[j, iL] = 1/C_j`` and ``k = B[SOC, iL] = -1/Qnom``.  With ``i = i_k`` on
``[t_k, t_k+1)``, step ``h_k`` and ``a_jk = exp(lambda_j h_k)``, the solution at the samples is, in
closed form,

    v_j[k+1] = a_jk v_j[k] + g_j (a_jk - 1) / lambda_j i_k,      SOC[k+1] = SOC[k] + k i_k h_k,

(``g_j (a_jk - 1)/lambda_j = R_j (1 - a_jk)``), and the output at sample ``k`` is the ``Vterm`` row of
``C``, ``D`` with ``Voc = OCV(SOC[k])``: ``Vterm[k] = OCV(SOC[k]) - sum_j v_j[k] - Rs i_k`` (the
right-hand limit, with ``i_k`` already applied: the convention of :func:`model.simulate`, whose
``y[k]`` uses ``u[k]``).  On a uniform grid the recurrence is one ``scipy.signal.lfilter`` per pair
(C speed: a 1369-sample cycle with two pairs in ~0.1 ms); on a non-uniform grid a loop over the samples.  The
last sample's output uses ``i[-1]`` (the current from then on).

**Fit** (:func:`fit_cell`): the terminal-voltage residual ``Vterm_model - V_measured`` [V],
unweighted, minimised by :func:`model.identification.identify.fit` over the OCV coefficients, ``Rs``,
``R_1, C_1, ..., R_n, C_n``.  The OCV is a polynomial in ``SOC - SOC0`` (:data:`OCV_MODELS`):
``affine`` (default) ``E0 + E1 (SOC - SOC0)``, or ``quadratic`` with a further ``E2 (SOC - SOC0)^2``.
All parameters but ``E2`` are log-scaled (positive: an OCV that rises with SOC); ``E2`` may take
either sign.  Why affine by default: a drive cycle of a few hundred seconds at under 1 C moves SOC by
1-3 %; over such a window a curvature term is not pinned by the OCV but by whatever dynamics the RC
pairs miss (studies/battery_fit.py computes that comparison: the quadratic fits the fitting cycle
better and extrapolates worse).  ``E1`` is per unit of the SOC counted with the ``Qnom`` given (only
``E1 / Qnom``, the OCV's slope per coulomb, is determined; ``Qnom`` is not fitted).  The RC pairs
start at rest (``v_j = 0``).
Starts: ``E0`` the first measured voltage, ``E1`` 1 V per unit SOC, ``E2`` 0, ``Rs`` the median ratio
``-dV/di`` over the largest current steps, ``R_j`` equal to ``Rs`` and time constants
``TAU_STARTS`` (10 s, 200 s, ...); the ``n``-pair fit also starts from the ``n-1``-pair solution
with a new slow pair of small resistance, and the better of the two starts is kept.  Pairs are
reported in increasing time constant.  Search bounds :data:`BOUNDS` (wide: resistances 1 uOhm to
1 Ohm, capacitances 0.01 F to 1e8 F); a parameter that ends at one is flagged by
:func:`model.identification.identify.fit` as not identifiable ("at a bound").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.signal

from .identify import Fit, fit
from ..core.parameters import show_value
from ..core.subsystems import battery_rc_matrices

__all__ = ["CellResponse", "simulate_cell", "affine_ocv", "polynomial_ocv", "CellFit", "fit_cell", "parameter_names",
           "TAU_STARTS", "BOUNDS", "OCV_MODELS"]

#: starting time constants [s] of the pairs of :func:`fit_cell` (pair j starts at TAU_STARTS[j-1])
TAU_STARTS = (10.0, 200.0, 2000.0, 20000.0)


@dataclass(frozen=True)
class CellResponse:
    """Samples of a simulated cell; arrays of length ``len(t)`` (``v``: shape ``(len(t), n)``)."""

    t: np.ndarray        # [s]
    i: np.ndarray        # [A], i[k] held on [t[k], t[k+1])
    v: np.ndarray        # [V], RC-pair voltages
    SOC: np.ndarray      # [1]
    OCV: np.ndarray      # [V]
    Vterm: np.ndarray    # [V]


def _check(Rs, R, C, Qnom, t, i):
    R, C = np.atleast_1d(np.asarray(R, float)), np.atleast_1d(np.asarray(C, float))
    t, i = np.asarray(t, float).reshape(-1), np.asarray(i, float).reshape(-1)
    if R.shape != C.shape or R.ndim != 1:
        raise ValueError(f"R and C: one value each per RC pair (got shapes {R.shape} and {C.shape})")
    for name, val in (("Rs", np.atleast_1d(Rs)), ("R", R), ("C", C), ("Qnom", np.atleast_1d(Qnom))):
        if not np.all(np.isfinite(val)) or np.any(val <= 0) and name != "Rs" or np.any(val < 0):
            raise ValueError(f"{name} = {val.tolist()}: must be finite and > 0 (Rs >= 0)")
    if t.size < 2 or t.size != i.size:
        raise ValueError(f"t and i: equal lengths >= 2 (got {t.size} and {i.size})")
    if np.any(np.diff(t) <= 0):
        k = int(np.nonzero(np.diff(t) <= 0)[0][0]) + 1
        raise ValueError(f"t: must be strictly increasing (row {k}: {show_value(t[k])} after {show_value(t[k - 1])})")
    return R, C, t, i


def simulate_cell(Rs: float, R, C, Qnom: float, t, i, ocv: Callable, soc0: float, v0=None) -> CellResponse:
    """The n-RC cell (module docstring) under the zero-order-hold current ``i`` on the grid ``t``.

    ``R``, ``C``: one value per pair (``n = len(R)``); ``Qnom`` [C]; ``ocv(SOC) -> V`` (vectorised);
    ``soc0`` the SOC at ``t[0]``; ``v0`` the pair voltages at ``t[0]`` (default 0: at rest)."""
    R, C, t, i = _check(Rs, R, C, Qnom, t, i)
    v0 = np.zeros(R.size) if v0 is None else np.asarray(v0, float).reshape(R.size)
    return _simulate(float(Rs), R, C, float(Qnom), t, np.diff(t), i, ocv, float(soc0), v0)


def _simulate(Rs, R, C, Qnom, t, h, i, ocv, soc0, v0) -> CellResponse:
    """:func:`simulate_cell` without the argument checks (``h = diff(t)``): the fit's inner loop."""
    n, N = R.size, t.size
    A, B, Cm, D = battery_rc_matrices(Rs, list(R), list(C), Qnom, "thevenin")
    lam, g, k = np.diag(A)[:n], B[:n, 1], B[n, 1]          # pair poles, pair and SOC input gains (of iL)
    c_v, c_soc, d_voc, d_i = Cm[-1, :n], Cm[-1, n], D[-1, 0], D[-1, 1]     # the Vterm row
    v = np.empty((N, n))
    if h.max() - h.min() <= 1e-12 * h.max():
        a = np.exp(lam * h.mean())
        b = g * (a - 1.0) / lam
        for j in range(n):
            # y[k] = a y[k-1] + b x[k-1], y[0] = zi = v0
            v[:, j], _ = scipy.signal.lfilter([0.0, b[j]], [1.0, -a[j]], i, zi=[v0[j]])
    else:
        a = np.exp(h[:, None] * lam[None, :])
        b = g[None, :] * (a - 1.0) / lam[None, :]
        v[0] = v0
        for m in range(N - 1):
            v[m + 1] = a[m] * v[m] + b[m] * i[m]
    soc = soc0 + k * np.concatenate([[0.0], np.cumsum(i[:-1] * h)])
    E = np.asarray(ocv(soc), float)
    return CellResponse(t=t, i=i, v=v, SOC=soc, OCV=E, Vterm=d_voc * E + v @ c_v + c_soc * soc + d_i * i)


def affine_ocv(E0: float, E1: float, soc0: float) -> Callable[[np.ndarray], np.ndarray]:
    """``OCV(SOC) = E0 + E1 (SOC - soc0)`` [V]: the fit's open-circuit voltage (module docstring)."""
    return lambda soc: E0 + E1 * (np.asarray(soc) - soc0)


#: OCV parametrisations of :func:`fit_cell`: name -> its coefficients (``OCV = sum_k E_k (SOC - SOC0)^k``)
OCV_MODELS = {"affine": ("E0", "E1"), "quadratic": ("E0", "E1", "E2")}


def _ocv_terms(ocv: str) -> tuple[str, ...]:
    if ocv not in OCV_MODELS:
        raise ValueError(f"ocv = {ocv!r}: must be one of {list(OCV_MODELS)}")
    return OCV_MODELS[ocv]


def parameter_names(n: int, ocv: str = "affine") -> tuple[str, ...]:
    """The OCV coefficients (``E0, E1`` [, ``E2``]), ``Rs``, then ``Rth, Cth`` (n = 1, the paper's symbols)
    or ``R1, C1, ..., Rn, Cn``."""
    pairs = ("Rth", "Cth") if n == 1 else tuple(x for j in range(1, n + 1) for x in (f"R{j}", f"C{j}"))
    return _ocv_terms(ocv) + ("Rs",) + pairs


def polynomial_ocv(coefs, soc0: float) -> Callable[[np.ndarray], np.ndarray]:
    """``OCV(SOC) = sum_k coefs[k] (SOC - soc0)^k`` [V] (:func:`affine_ocv` for two coefficients)."""
    c = [float(x) for x in coefs]

    def ocv(soc):
        x = np.asarray(soc) - soc0
        out = np.zeros(np.shape(x)) + c[-1]
        for ck in c[-2::-1]:
            out = out * x + ck
        return out
    return ocv


@dataclass(frozen=True)
class CellFit:
    """:func:`fit_cell`'s result: the :class:`model.identification.identify.Fit` (parameters in :func:`parameter_names`
    order, pairs in increasing time constant), the setting it was fitted in, and its response."""

    n: int
    fit: Fit
    soc0: float
    Qnom: float
    response: CellResponse
    ocv: str = "affine"

    def params(self) -> dict[str, float]:
        return dict(zip(self.fit.names, self.fit.estimate.tolist()))

    def simulate(self, t, i, soc0: float | None = None) -> CellResponse:
        """The fitted cell on another current (from rest, at ``soc0``, default the fit's; the OCV is the
        fitted one, a polynomial in ``SOC - fit.soc0``)."""
        return _simulate_theta(self.fit.estimate, self.n, len(_ocv_terms(self.ocv)), self.Qnom, t, i, self.soc0,
                               self.soc0 if soc0 is None else soc0)


def _simulate_theta(theta, n, m, Qnom, t, i, soc_ref, soc0, checked: bool = False) -> CellResponse:
    """``theta`` = ``m`` OCV coefficients, ``Rs``, then ``(R_j, C_j)`` per pair.  ``checked``: ``t`` and
    ``i`` are float arrays already validated (the fit's residuals), so the checks are skipped."""
    R, C = np.asarray(theta[m + 1::2][:n], float), np.asarray(theta[m + 2::2][:n], float)
    ocv = polynomial_ocv(theta[:m], soc_ref)
    if not checked:
        return simulate_cell(theta[m], R, C, Qnom, t, i, ocv, soc0)
    return _simulate(float(theta[m]), R, C, float(Qnom), t, np.diff(t), i, ocv, float(soc0), np.zeros(n))


#: search bounds of :func:`fit_cell` (a parameter that ends at one is reported not identifiable, "at a bound")
BOUNDS = {"E0": (1.0, 6.0), "E1": (1e-3, 100.0), "E2": (-1e4, 1e4), "R": (1e-6, 1.0), "C": (1e-2, 1e8)}


def _bounds(n: int, ocv: str = "affine") -> tuple[np.ndarray, np.ndarray]:
    keys = list(_ocv_terms(ocv)) + ["R"] + ["R", "C"] * n
    return np.array([BOUNDS[k][0] for k in keys]), np.array([BOUNDS[k][1] for k in keys])


def _rs_start(i: np.ndarray, V: np.ndarray) -> float:
    di, dV = np.diff(i), np.diff(V)
    big = np.abs(di) >= np.quantile(np.abs(di), 0.9)
    big &= np.abs(di) > 0
    r = -dV[big] / di[big]
    r = r[r > 0]
    return float(np.median(r)) if r.size else 1e-2


def _order(theta: np.ndarray, n: int, m: int = 2) -> np.ndarray:
    """Permutation of the parameters that puts the pairs in increasing time constant."""
    tau = theta[m + 1::2][:n] * theta[m + 2::2][:n]
    perm = list(range(m + 1))
    for j in np.argsort(tau, kind="stable"):
        perm += [m + 1 + 2 * int(j), m + 2 + 2 * int(j)]
    return np.array(perm)


def fit_cell(t, i, V, n: int, Qnom: float, soc0: float, *, ocv: str = "affine", level: float = 0.95,
             start: "CellFit | None" = None, **fit_kwargs) -> CellFit:
    """Fit the n-RC cell with a polynomial OCV (``ocv``: :data:`OCV_MODELS`, default affine) to the terminal
    voltage ``V`` [V] under the current ``i`` (module docstring: residual, parametrisation, starts).
    ``start``: a fit with ``n - 1`` pairs and the same ``ocv`` to start from as well.  Keywords go to
    :func:`model.identification.identify.fit` (and on to ``least_squares``)."""
    t, i, V = (np.asarray(x, float).reshape(-1) for x in (t, i, V))
    if not (t.size == i.size == V.size):
        raise ValueError(f"t, i, V: equal lengths (got {t.size}, {i.size}, {V.size})")
    if n < 1 or n > len(TAU_STARTS):
        raise ValueError(f"n = {n}: between 1 and {len(TAU_STARTS)} RC pairs")
    names = parameter_names(n, ocv)
    m = len(_ocv_terms(ocv))

    _check(1.0, np.ones(n), np.ones(n), Qnom, t, i)

    def residuals(theta):
        return _simulate_theta(theta, n, m, Qnom, t, i, soc0, soc0, checked=True).Vterm - V

    rs = _rs_start(i, V)
    starts = [np.array([V[0], 1.0] + [0.0] * (m - 2) + [rs] + [x for tau in TAU_STARTS[:n] for x in (rs, tau / rs)])]
    if start is not None:
        if start.n != n - 1 or start.ocv != ocv:
            raise ValueError(f"start: a fit with {n - 1} pairs and ocv {ocv!r} (got {start.n}, {start.ocv!r})")
        s = start.fit.estimate
        tau_new = 10.0 * max(s[m + 1::2] * s[m + 2::2]) if n > 1 else TAU_STARTS[0]
        r_new = 0.05 * s[m]
        starts.append(np.concatenate([s, [r_new, tau_new / r_new]]))
    kw = {"x_scale": "jac", "xtol": 1e-12, "ftol": 1e-12, "gtol": 1e-12, "max_nfev": 2000} | fit_kwargs
    lo, hi = _bounds(n, ocv)
    inner_lo = np.where(lo > 0, lo * 1.01, lo + 0.01 * (hi - lo))
    inner_hi = np.where(hi > 0, hi * 0.99, hi - 0.01 * (hi - lo))
    logs = np.array([k != "E2" for k in names])      # E2 may be either sign: searched linearly
    best = None
    for x0 in starts:
        f = fit(residuals, names, np.clip(x0, inner_lo, inner_hi), lower=lo, upper=hi, level=level,
                log_scale=logs, **kw)
        if best is None or f.residual_rms < best.residual_rms:
            best = f
    perm = _order(best.estimate, n, m)
    if np.any(perm != np.arange(perm.size)):
        best = _permute(best, perm)
    return CellFit(n=n, fit=best, soc0=soc0, Qnom=Qnom, ocv=ocv,
                   response=_simulate_theta(best.estimate, n, m, Qnom, t, i, soc0, soc0))


def _permute(f: Fit, perm: np.ndarray) -> Fit:
    """The same fit with the pair parameters' values moved to the pair order ``perm`` (names stay): every
    per-parameter field of the :class:`model.identification.identify.Fit` (a field left out would keep its default)."""
    import dataclasses

    take = lambda a: np.asarray(a)[perm] if np.size(a) == perm.size else a
    reason = tuple(f.reason[j] for j in perm) if len(f.reason) == perm.size else f.reason
    cov = np.asarray(f.covariance)[np.ix_(perm, perm)]
    return dataclasses.replace(f, estimate=take(f.estimate), std=take(f.std), ci_low=take(f.ci_low),
                               ci_high=take(f.ci_high), identifiable=take(f.identifiable), covariance=cov,
                               rel_halfwidth=take(f.rel_halfwidth), reason=reason, linearity=take(f.linearity),
                               log_scale=take(f.log_scale),
                               jacobian=(np.asarray(f.jacobian)[:, perm] if np.shape(f.jacobian)[1:] == perm.shape
                                         else f.jacobian))
