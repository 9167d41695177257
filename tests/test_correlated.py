"""model.identification.correlated: least-squares intervals under correlated residuals.

- coverage on a synthetic case with an AR(1) error of known correlation (phi = 0.9 on 1369 samples, the
  battery cycle's length; phi = 0.99 on 10000): over fixed seeds the nominal 95 % sandwich interval of the
  offset covers the truth within the binomial tolerance of 95 %, every other parameter at least that often,
  while the white-residual interval of the offset covers far less;
- the wrapper on a model.identification.identify.Fit gives the same covariance as the sandwich of the design matrix, and
  about the white interval when the residuals are white;
- the integrated autocorrelation time of a long AR(1) sequence is (1 + phi) / (1 - phi).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal
import scipy.stats

from model.identification.correlated import correlated_intervals, integrated_time, sandwich_covariance
from model.identification.identify import fit

LEVEL = 0.95


def _design(N: int) -> np.ndarray:
    """An offset, a piecewise-constant 'current' and its first-order lag (30 samples): a linear cell model."""
    rng = np.random.default_rng(123)
    cur = np.repeat(rng.uniform(-1.0, 2.0, N // 10 + 1), 10)[:N]
    a = np.exp(-1.0 / 30.0)
    return np.column_stack([np.ones(N), cur, scipy.signal.lfilter([0.0, 1.0 - a], [1.0, -a], cur)])


def _ar1(phi: float, N: int, seed: int, sd: float = 1e-3) -> np.ndarray:
    """A stationary AR(1) sequence of standard deviation ``sd``."""
    rng = np.random.default_rng(seed)
    e = scipy.signal.lfilter([1.0], [1.0, -phi], np.sqrt(1 - phi ** 2) * rng.standard_normal(N),
                             zi=[phi * rng.standard_normal()])[0]
    return sd * e


@pytest.mark.parametrize("phi,N,seeds", [(0.9, 1369, 300), (0.99, 10000, 200)])
def test_coverage_under_ar1_error(phi, N, seeds):
    X = _design(N)
    beta = np.array([3.9, -0.03, -0.015])
    hit_w = np.zeros(3)
    hit_c = np.zeros(3)
    dof = N - 3
    qw = scipy.stats.t.ppf(0.5 + LEVEL / 2, dof)
    for s in range(seeds):
        y = X @ beta + _ar1(phi, N, s)
        b = np.linalg.lstsq(X, y, rcond=None)[0]
        r = y - X @ b
        Cw = (r @ r / dof) * np.linalg.inv(X.T @ X)
        C, tau, _, _ = sandwich_covariance(X, r)
        qc = scipy.stats.t.ppf(0.5 + LEVEL / 2, max(N / tau - 3, 1.0))
        hit_w += np.abs(b - beta) <= qw * np.sqrt(np.diag(Cw))
        hit_c += np.abs(b - beta) <= qc * np.sqrt(np.diag(C))
    lo = scipy.stats.binom.ppf(1e-4, seeds, LEVEL)        # two-sided 2e-4 binomial tolerance around 95 %
    hi = scipy.stats.binom.isf(1e-4, seeds, LEVEL)
    assert lo <= hit_c[0] <= hi, (hit_c / seeds)          # the offset: the window's own case, honest
    assert np.all(hit_c >= lo), (hit_c / seeds)           # the others at least nominal (conservative)
    assert hit_w[0] / seeds < 0.5                         # white intervals: far below their claim


@pytest.mark.parametrize("phi", [0.0, 0.5, 0.9])
def test_integrated_time_of_ar1(phi):
    tau, M = integrated_time(_ar1(phi, 200_000, 7))
    assert tau == pytest.approx((1 + phi) / (1 - phi), rel=0.05)
    assert M >= 5 * tau - 1


def test_wrapper_on_a_fit_is_the_sandwich_and_white_when_the_residuals_are():
    N = 1369
    X = _design(N)
    beta = np.array([3.9, -0.03, -0.015])
    for phi in (0.0, 0.9):
        y = X @ beta + _ar1(phi, N, 11)
        f = fit(lambda th: X @ th - y, ["a", "b", "c"], [1.0, 0.0, 0.0], log_scale=False, max_rel_halfwidth=None)
        ci = correlated_intervals(f)
        C, tau, M, _ = sandwich_covariance(X, f.residuals)
        np.testing.assert_allclose(ci.covariance, C, rtol=1e-6)
        assert (ci.tau, ci.window) == (tau, M) and ci.n_eff == pytest.approx(N / tau)
        half = scipy.stats.t.ppf(0.975, ci.dof) * np.sqrt(np.diag(C))
        np.testing.assert_allclose(ci.ci_high - f.estimate, half, rtol=1e-6)
        np.testing.assert_allclose(f.estimate - ci.ci_low, half, rtol=1e-6)
        if phi == 0.0:
            assert np.all(np.abs(ci.inflation - 1.0) < 0.2)   # white residuals: about the white interval
        else:
            assert np.all(ci.inflation > 1.5)


def test_log_parameters_keep_their_interval_shape():
    """A log-scaled parameter's interval is exp(z +- q' s'): its ends' ratio to the estimate are reciprocal."""
    N = 1369
    X = _design(N)
    y = X @ np.array([3.9, 0.03, 0.015]) + _ar1(0.9, N, 3)
    f = fit(lambda th: X @ th - y, ["a", "b", "c"], [3.0, 0.02, 0.02], log_scale=True, max_rel_halfwidth=None)
    ci = correlated_intervals(f)
    np.testing.assert_allclose(ci.ci_high / f.estimate, f.estimate / ci.ci_low, rtol=1e-9)
    assert np.all(ci.ci_low < f.ci_low) and np.all(ci.ci_high > f.ci_high)
