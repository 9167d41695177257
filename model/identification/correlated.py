"""Least-squares intervals when the residuals are correlated in time: the sandwich covariance with the
residuals' own autocorrelation.

:func:`model.identification.identify.fit` computes its intervals as if the residuals were white: ``C_z = s^2 (J^T J)^-1``.
When the residuals ``r_k`` are a stationary sequence correlated over samples (model error of an equivalent
circuit fitted to a physics-based cell, a drifting sensor), the covariance of the least-squares estimate is the
sandwich

    C_z = (J^T J)^-1  J^T Sigma J  (J^T J)^-1,        Sigma_kl = gamma(|k - l|),

with ``gamma`` the residuals' autocovariance.  Its white-noise special case ``gamma(h) = s^2 [h = 0]`` is
``fit``'s covariance.  Choices (also in docs/battery_fit.md):

* **Autocovariance.**  ``gamma(h)`` is estimated from the residuals at the estimate (the usual biased estimator
  ``sum_k r_k r_(k+h) / N``, residual mean removed, by FFT) and scaled by ``N / dof`` (``dof = N - n_params``)
  so that at ``h = 0`` it is ``fit``'s ``s^2``: with white residuals the sandwich reduces to ``fit``'s
  covariance (to the window's sampling noise).
* **Window** (the truncation rule).  ``gamma(h)`` is used for ``|h| <= M`` with a rectangular window and ``M``
  the smallest lag with ``M >= c tau(M)`` (Sokal's automatic window, ``c`` = :data:`WINDOW_C` = 5), where
  ``tau(M) = 1 + 2 sum_(h=1..M) rho(h)`` is the integrated autocorrelation time (``rho = gamma / gamma(0)``).
  For an AR(1) sequence of coefficient ``phi`` the window then reaches ``5 (1 + phi) / (1 - phi)`` lags, where
  the neglected tail ``phi^M`` is below ``1e-4`` for ``phi >= 0.9``.  The rectangular window is unbiased where
  a Bartlett taper would lose ~10 % of the variance at that window; a middle matrix ``J^T Sigma J`` that comes
  out indefinite (sampling noise of a rectangular window) has its negative eigenvalues set to 0.
* **Bias of the residuals' autocovariance.**  The fit removes from the residuals their components along its
  own Jacobian's columns, and slow columns (an offset, a trend) take a large share of the low-frequency error
  with them: the windowed sum of the residuals' autocovariance falls short of the error's (for an offset alone
  by a fraction ``(2 M + 1) / N``).  ``Sigma`` is divided by the fraction that survives, computed exactly for
  an error of the estimated shape, ``bias = tr(A (I - H) K (I - H)) / tr(A K)`` (``H`` the fit's projection,
  ``A`` the window of ones, ``K`` the banded Toeplitz of the estimated autocovariance; floored at
  :data:`MIN_BIAS_FACTOR`).  This is one correction for all parameters: exact on average for the offset
  direction, conservative (wider than needed) for parameters seen through fast regressors.
* **Regressors enter.**  ``J^T Sigma J = sum_h gamma(h) sum_k J_k J_(k+h)^T``: the inflation of a parameter's
  variance is the sum of the residuals' autocorrelation weighted by its own column's.  A constant column (an
  offset such as ``E0``) is inflated by the full ``tau``; a column that changes sign every few samples (a
  series resistance seen through current steps) much less.  The effective sample size ``N / tau`` is reported
  as the residuals' summary (exact for an offset), not used as one factor for all parameters.
* **Quantile.**  Student's t with ``max(N / tau - n_params, 1)`` degrees of freedom: the variance is estimated
  from about ``N / tau`` independent pieces of information, not ``N``.
* **Ends.**  Each end of ``fit``'s interval, in its search coordinate (``ln theta`` for log parameters), is
  moved out from the estimate by ``k_i = q' s'_i / (q s_i)`` (``s'`` the sandwich standard error, ``q'`` its
  quantile; ``s``, ``q`` the white ones).  Where ``fit`` kept the symmetric Jacobian interval this is exactly
  ``z +- q' s'``; where its linearisation rule widened one end along the profile, the asymmetry is kept.
  The cost is not re-checked for curvature over the wider interval.

Assumed: the residual sequence is stationary and independent of the regressors (here: the model error over
the cycle behaves like one stationary process), on a uniform sample grid.  What the interval then covers: the
parameters of the best approximation *of this model structure* to the data-generating system over this
input, i.e. the values the fit would return on another realisation of the same correlated error; not the
model error itself, and not a "true" parameter of a system the model does not contain.  No file I/O.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.signal
import scipy.stats

from .identify import Fit

__all__ = ["WINDOW_C", "autocovariance", "integrated_time", "sandwich_covariance", "CorrelatedIntervals",
           "correlated_intervals"]

#: Sokal's window constant: the autocorrelation is summed up to the first lag M >= WINDOW_C * tau(M)
WINDOW_C = 5.0
#: the bias correction never divides Sigma by more than 1 / MIN_BIAS_FACTOR
MIN_BIAS_FACTOR = 0.25


def autocovariance(r, max_lag: int | None = None, demean: bool = True) -> np.ndarray:
    """``gamma(h) = sum_k x_k x_(k+h) / N`` for ``h = 0 .. max_lag`` (default ``N - 1``), ``x = r - mean(r)``
    (``x = r`` with ``demean=False``)."""
    x = np.asarray(r, float).reshape(-1)
    N = x.size
    if N < 2:
        raise ValueError(f"r: at least 2 samples for an autocovariance (got {N})")
    if demean:
        x = x - x.mean()
    max_lag = N - 1 if max_lag is None else int(max_lag)
    if not 0 <= max_lag < N:
        raise ValueError(f"max_lag = {max_lag}: must be in [0, {N - 1}]")
    nfft = 1 << (2 * N - 1).bit_length()
    f = np.fft.rfft(x, nfft)
    return np.fft.irfft(f * np.conj(f), nfft)[:max_lag + 1] / N


def integrated_time(r, c: float = WINDOW_C) -> tuple[float, int]:
    """``(tau, M)``: the integrated autocorrelation time ``1 + 2 sum_(h=1..M) rho(h)`` of ``r`` and Sokal's
    window ``M`` (the smallest lag with ``M >= c tau(M)``; ``N - 1`` if none).  ``N / tau`` is the effective
    sample size of the mean of ``r``.  A sequence of zeros has ``tau = 1``."""
    if not (np.isfinite(c) and c > 0):
        raise ValueError(f"c = {c}: the window constant must be a positive finite number")
    g = autocovariance(r)
    if not g[0] > 0:
        return 1.0, 0
    taus = 2.0 * np.cumsum(g / g[0]) - 1.0                 # taus[M] = 1 + 2 sum_(1..M) rho
    ok = np.nonzero(np.arange(g.size) >= c * taus)[0]
    M = int(ok[0]) if ok.size else g.size - 1
    return float(taus[M]), M


def _toeplitz_apply(kernel: np.ndarray, X: np.ndarray) -> np.ndarray:
    """``T X`` for the symmetric banded Toeplitz ``T`` with ``T_kl = kernel[M + k - l]`` (``kernel`` of length
    ``2 M + 1``), column by column."""
    X = X.reshape(X.shape[0], -1)
    if kernel.size == 1:
        return kernel[0] * X
    return np.column_stack([scipy.signal.fftconvolve(X[:, j], kernel, mode="same") for j in range(X.shape[1])])


def sandwich_covariance(J, r, dof: int | None = None, c: float = WINDOW_C) -> tuple[np.ndarray, float, int, float]:
    """``(C, tau, M, bias)``: the sandwich covariance of the least-squares estimate with Jacobian ``J``
    (``N x p``, full column rank) and residuals ``r`` (length ``N``), ``Sigma`` from the residuals'
    autocovariance over Sokal's window, divided by ``bias``, the fraction of the windowed sum that the fit
    itself removed from the residuals (module docstring); ``dof`` default ``N - p``."""
    J = np.asarray(J, float)
    r = np.asarray(r, float).reshape(-1)
    if J.ndim != 2 or J.shape[0] != r.size:
        raise ValueError(f"J: expected shape ({r.size}, p) to match the {r.size} residuals, got {J.shape}")
    N, p = J.shape
    dof = N - p if dof is None else int(dof)
    if dof < 1:
        raise ValueError(f"dof = {dof}: need more residuals ({N}) than parameters ({p})")
    tau, M = integrated_time(r, c)
    g = autocovariance(r, M, demean=False)
    K = np.concatenate([g[:0:-1], g])                      # gamma(-M .. M): Sigma's band
    # bias: E[r' A r] = tr(A (I - H) Sigma (I - H)) with H = Q Q' the fit's projection and A the window of ones;
    # with Sigma of the shape K, the fraction of tr(A Sigma) that survives the projection
    A = np.ones(2 * M + 1)
    Q = np.linalg.qr(J)[0]
    lags = np.arange(-M, M + 1)
    tr_AK = float(np.sum((N - np.abs(lags)) * A * K))
    AQ = _toeplitz_apply(A, Q)
    KAQ = _toeplitz_apply(K, AQ)
    tr_proj = tr_AK - 2.0 * float(np.sum(Q * KAQ)) + float(np.sum((Q.T @ AQ) * (Q.T @ _toeplitz_apply(K, Q))))
    bias = tr_proj / tr_AK if tr_AK > 0 else 1.0
    bias = min(max(bias, MIN_BIAS_FACTOR), 1.0)
    Sigma_band = K * (N / dof) / bias
    mid = J.T @ _toeplitz_apply(Sigma_band, J)
    mid = 0.5 * (mid + mid.T)
    w, V = np.linalg.eigh(mid)
    mid = (V * np.clip(w, 0.0, None)) @ V.T
    bread = np.linalg.pinv(J.T @ J)
    return bread @ mid @ bread, tau, M, float(bias)


@dataclass(frozen=True)
class CorrelatedIntervals:
    """:func:`correlated_intervals`'s result, per parameter in the fit's order (NaN where the fit found a
    parameter not identifiable)."""

    names: tuple[str, ...]
    std: np.ndarray          # physical units (delta method)
    ci_low: np.ndarray
    ci_high: np.ndarray
    inflation: np.ndarray    # k_i: the interval's distance from the estimate over the white one's (search coords)
    covariance: np.ndarray   # physical units
    covariance_z: np.ndarray  # search coordinates (ln theta for log parameters)
    bias: float              # fraction of the windowed autocovariance the fit left in the residuals
    tau: float               # integrated autocorrelation time of the residuals [samples]
    window: int              # Sokal's window M [samples]
    n_eff: float             # N / tau
    dof: float               # of the quantile
    level: float


def correlated_intervals(f: Fit, c: float = WINDOW_C) -> CorrelatedIntervals:
    """The sandwich intervals (module docstring) of a :class:`model.identification.identify.Fit` at its ``level``, from the
    Jacobian and residuals it carries.  Parameters the fit found not identifiable get NaN (they are left out
    of the sandwich, as their directions are of the white covariance)."""
    J, r = np.asarray(f.jacobian, float), np.asarray(f.residuals, float)
    n = len(f.names)
    if J.shape != (r.size, n) or len(f.log_scale) != n:
        raise ValueError(f"fit: carries no Jacobian / log_scale of shape ({r.size}, {n}) (got {J.shape}); "
                         "it must come from model.identification.identify.fit")
    ok = np.asarray(f.identifiable, bool)
    logs = np.asarray(f.log_scale, bool)
    theta = np.asarray(f.estimate, float)
    N = r.size
    Cz = np.full((n, n), np.nan)
    tau, M = integrated_time(r, c)
    bias = np.nan
    if ok.any():
        Cz[np.ix_(ok, ok)], tau, M, bias = sandwich_covariance(J[:, ok], r, dof=N - n, c=c)
    n_eff = N / tau
    dof = max(n_eff - n, 1.0)
    q_new = scipy.stats.t.ppf(0.5 + f.level / 2, dof)
    q_white = scipy.stats.t.ppf(0.5 + f.level / 2, f.dof)
    scale = np.where(logs, theta, 1.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        sz_new = np.sqrt(np.diag(Cz))
        sz_white = np.sqrt(np.diag(np.asarray(f.covariance, float))) / np.abs(scale)
        k = (q_new * sz_new) / (q_white * sz_white)
        to_z = lambda x: np.where(logs, np.log(np.where(logs, x, 1.0)), x)
        z = to_z(theta)
        zl = z + k * (to_z(np.asarray(f.ci_low, float)) - z)
        zh = z + k * (to_z(np.asarray(f.ci_high, float)) - z)
        back = lambda x: np.where(logs, np.exp(np.where(logs, x, 0.0)), x)
        lo, hi = back(zl), back(zh)
    lo, hi, k = (np.where(ok, a, np.nan) for a in (lo, hi, k))
    cov = Cz * np.outer(scale, scale)
    return CorrelatedIntervals(names=tuple(f.names), std=np.where(ok, np.abs(scale) * sz_new, np.nan), ci_low=lo,
                               ci_high=hi, inflation=k, covariance=cov, covariance_z=Cz, bias=float(bias), tau=float(tau),
                               window=int(M), n_eff=float(n_eff), dof=float(dof), level=float(f.level))
