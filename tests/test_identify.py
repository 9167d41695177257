"""model.identification.identify: intervals equal the textbook formulas on problems with known answers; the identifiability
rule flags what the data cannot determine; intervals cover the truth at their stated rate."""

import numpy as np
import pytest
import scipy.stats

from model.identification.identify import Fit, fit


def _regression(seed=0, n=40, beta=(2.0, -0.7), noise=0.3):
    rng = np.random.default_rng(seed)
    x = np.linspace(0.0, 5.0, n)
    X = np.column_stack([np.ones(n), x])
    y = X @ np.asarray(beta) + noise * rng.standard_normal(n)
    return X, y


def _textbook(X, y, level=0.95, sigma=None):
    n, p = X.shape
    XtX_inv = np.linalg.inv(X.T @ X)
    b = XtX_inv @ X.T @ y
    rss = float(np.sum((y - X @ b) ** 2))
    s2 = rss / (n - p) if sigma is None else sigma ** 2
    se = np.sqrt(np.diag(s2 * XtX_inv))
    q = scipy.stats.t.ppf(0.5 + level / 2, n - p) if sigma is None else scipy.stats.norm.ppf(0.5 + level / 2)
    return b, se, b - q * se, b + q * se, s2 * XtX_inv


@pytest.mark.parametrize("sigma", [None, 0.3])
def test_linear_regression_matches_textbook(sigma):
    X, y = _regression()
    b, se, lo, hi, cov = _textbook(X, y, sigma=sigma)
    f = fit(lambda th: y - X @ th, ["a", "b"], [1.0, 1.0], sigma=sigma, log_scale=False)
    assert isinstance(f, Fit) and f.success and f.identifiable.all()
    np.testing.assert_allclose(f.estimate, b, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(f.std, se, rtol=1e-6)
    np.testing.assert_allclose(f.ci_low, lo, rtol=1e-6)
    np.testing.assert_allclose(f.ci_high, hi, rtol=1e-6)
    np.testing.assert_allclose(f.covariance, cov, rtol=1e-6, atol=1e-12)
    assert f.dof == X.shape[0] - 2
    np.testing.assert_allclose(f.residual_rms, np.sqrt(np.mean((y - X @ b) ** 2)), rtol=1e-7)
    t = f.table()
    assert list(t.columns[:5]) == ["parameter", "estimate", "ci_low", "ci_high", "identifiable"]
    assert list(t["parameter"]) == ["a", "b"] and t["identifiable"].all()


def test_log_scale_interval_is_textbook_in_log_coordinates():
    # y = ln(p) + ln(q) x: linear in z = ln(theta), so the log-scale interval is exp(textbook interval of z)
    X, y = _regression(seed=3, beta=(np.log(2.0), np.log(0.5)), noise=0.05)
    b, se, lo, hi, _ = _textbook(X, y)
    f = fit(lambda th: y - X @ np.log(th), ["p", "q"], [1.0, 1.0])
    np.testing.assert_allclose(np.log(f.estimate), b, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(f.ci_low, np.exp(lo), rtol=1e-6)
    np.testing.assert_allclose(f.ci_high, np.exp(hi), rtol=1e-6)
    np.testing.assert_allclose(f.std, f.estimate * se, rtol=1e-6)   # delta method
    assert np.all(f.ci_low > 0)


@pytest.mark.parametrize("log_scale", [True, False])
def test_product_only_both_flagged(log_scale):
    rng = np.random.default_rng(1)
    x = np.linspace(0.0, 1.0, 50)
    y = 3.0 * x + 0.01 * rng.standard_normal(x.size)          # a * b = 3
    f = fit(lambda th: y - th[0] * th[1] * x, ["a", "b"], [1.0, 2.0], log_scale=log_scale)
    assert not f.identifiable.any()
    assert np.isnan(f.std).all() and np.isnan(f.ci_low).all() and np.isnan(f.ci_high).all()
    assert np.isnan(f.covariance).all()
    assert all("only a combination" in r for r in f.reason)
    # the product itself is determined
    assert abs(f.estimate[0] * f.estimate[1] - 3.0) < 0.01
    assert f.singular_values[-1] < 1e-6 * f.singular_values[0]


def test_product_flagged_but_independent_parameter_kept():
    rng = np.random.default_rng(2)
    x = np.linspace(0.0, 1.0, 60)
    y = 3.0 * x + 0.5 + 0.01 * rng.standard_normal(x.size)
    f = fit(lambda th: y - th[0] * th[1] * x - th[2], ["a", "b", "c"], [1.0, 2.0, 1.0])
    assert list(f.identifiable) == [False, False, True]
    assert f.ci_low[2] < 0.5 < f.ci_high[2]


def test_residuals_not_depending_on_a_parameter():
    x = np.linspace(0.0, 1.0, 30)
    y = 2.0 * x + 0.01 * np.random.default_rng(4).standard_normal(x.size)
    f = fit(lambda th: y - th[0] * x, ["k", "unused"], [1.0, 5.0])
    assert list(f.identifiable) == [True, False]
    assert "do not depend" in f.reason[1]
    assert np.isfinite(f.std[0]) and np.isnan(f.std[1])


def test_practical_unidentifiability_by_interval_width():
    # y = A (1 - exp(-t/tau)) seen over t << tau: only the initial slope A/tau is well determined
    rng = np.random.default_rng(5)
    t = np.linspace(0.0, 0.05, 40)
    A, tau = 1.0, 2.0
    y = A * (1 - np.exp(-t / tau)) + 1e-3 * rng.standard_normal(t.size)
    f = fit(lambda th: y - th[0] * (1 - np.exp(-t / th[1])), ["A", "tau"], [0.8, 1.5])
    assert not f.identifiable.any()
    assert all("half-width" in r or "combination" in r for r in f.reason)
    # the same model over t ~ 3 tau with the same noise is identified, and the interval covers the truth
    t2 = np.linspace(0.0, 6.0, 40)
    y2 = A * (1 - np.exp(-t2 / tau)) + 1e-3 * rng.standard_normal(t2.size)
    f2 = fit(lambda th: y2 - th[0] * (1 - np.exp(-t2 / th[1])), ["A", "tau"], [0.8, 1.5])
    assert f2.identifiable.all()
    assert np.all(f2.rel_halfwidth < 0.01)


def test_active_bound_not_identifiable():
    X, y = _regression(beta=(2.0, 0.7))
    f = fit(lambda th: y - X @ th, ["a", "b"], [1.0, 0.1], lower=[0.0, 0.0], upper=[1.5, 5.0])
    assert abs(f.estimate[0] - 1.5) < 1e-9
    assert not f.identifiable[0] and "bound" in f.reason[0]


def test_bad_arguments():
    X, y = _regression(n=5)
    with pytest.raises(ValueError, match="log_scale"):
        fit(lambda th: y - X @ th, ["a", "b"], [-1.0, 1.0])
    with pytest.raises(ValueError, match="more residuals than parameters"):
        fit(lambda th: y[:2] - X[:2] @ th, ["a", "b"], [1.0, 1.0], log_scale=False)
    with pytest.raises(ValueError, match="duplicated"):
        fit(lambda th: y - X @ th, ["a", "a"], [1.0, 1.0])
    with pytest.raises(ValueError, match="not all finite"):
        fit(lambda th: np.full(5, np.nan), ["a"], [1.0])


def _coverage_count(n_seeds, level=0.95):
    """Covers of the truth by the intervals of a nonlinear exponential-decay fit, over n_seeds noise draws."""
    t = np.linspace(0.0, 3.0, 30)
    A, k = 2.0, 1.3
    covers = np.zeros(2, int)
    for seed in range(n_seeds):
        rng = np.random.default_rng(100 + seed)
        y = A * np.exp(-k * t) + 0.05 * rng.standard_normal(t.size)
        f = fit(lambda th: y - th[0] * np.exp(-th[1] * t), ["A", "k"], [1.0, 1.0], level=level)
        assert f.identifiable.all()
        covers += (f.ci_low <= [A, k]) & ([A, k] <= f.ci_high)
    return covers


def test_coverage_at_stated_rate():
    n = 200
    covers = _coverage_count(n)
    # two-sided 99.9 % binomial acceptance band for p = 0.95
    lo, hi = scipy.stats.binom.ppf([0.0005, 0.9995], n, 0.95)
    assert np.all((covers >= lo) & (covers <= hi)), (covers, lo, hi)


def test_linearity_rule():
    # y = theta^3 x (linear-scale theta, truth 1): with small noise the quadratic model holds over the interval
    # (ratio ~1); with large noise the interval (relative half-width ~0.4, under the width rule's 0.5) spans a
    # range where theta^3 is far from linear: flagged by rule 4 alone
    x = np.linspace(0.5, 1.5, 40)
    e = np.random.default_rng(7).standard_normal(x.size)
    for noise, flagged in ((0.01, False), (6.0, True)):
        y = x + noise * e
        f = fit(lambda th: y - x * th[0] ** 3, ["theta"], [1.2], log_scale=False)
        assert f.identifiable[0] != flagged, (noise, f.reason, f.linearity)
        if flagged:
            assert f.rel_halfwidth[0] < 0.5 and "nonlinear" in f.reason[0] and not 0.5 <= f.linearity[0] <= 2.0
        else:
            assert abs(f.linearity[0] - 1.0) < 0.05


def test_linearity_is_one_for_a_linear_model():
    X, y = _regression(seed=11)
    f = fit(lambda th: y - X @ th, ["a", "b"], [1.0, 1.0], log_scale=False)
    np.testing.assert_allclose(f.linearity, 1.0, atol=1e-6)


def test_per_parameter_width_limit():
    # a parameter whose truth is 0 (linear scale): the relative-width rule is switched off for it only
    X, y = _regression(seed=12, beta=(0.0, 1.0))
    f = fit(lambda th: y - X @ th, ["offset", "slope"], [0.5, 0.5], log_scale=False,
            max_rel_halfwidth=[None, 0.5])
    assert f.identifiable.all() and f.ci_low[0] < 0.0 < f.ci_high[0]
    g = fit(lambda th: y - X @ th, ["offset", "slope"], [0.5, 0.5], log_scale=False)
    assert not g.identifiable[0] and "half-width" in g.reason[0] and g.identifiable[1]


def test_an_unbounded_interval_is_named_so_not_printed_as_inf():
    """A positive parameter the data barely see (log-scaled: the interval exp(z +- q s_z) overflows):
    flagged, and its reason says the interval is unbounded (reports must never print inf)."""
    rng = np.random.default_rng(3)
    noise = rng.normal(size=200)

    res = fit(lambda th: noise + 1e-9 * np.log(th[0]) + (th[1] - 2.0) * np.linspace(0, 1, 200), ["hidden", "seen"],
              [1.0, 1.0], max_nfev=50)
    i = res.names.index("hidden")
    assert not res.identifiable[i]
    assert "unbounded" in res.reason[i] and not any("inf" in r for r in res.reason)


def test_an_end_where_the_cost_rises_too_little_is_widened_not_flagged():
    """Rule 4: where the cost rises less than the quadratic model predicts (here the model saturates
    below its optimum), the interval is wider on that side, not undetermined: that end moves out to
    where the actual rise is q^2 s^2 (checked by evaluating the cost there), the other end stays the
    Jacobian one, and the parameter stays identifiable.  Where it never rises that far, it is flagged."""
    rng = np.random.default_rng(11)
    e = rng.normal(size=100)

    def residuals(k):
        def r(th):
            u = th[0] - 1.0
            g = u if u >= 0 else u / (1.0 - k * u)
            return e + g
        return r

    sigma = 1.0
    for k, widened in ((3.0, True), (12.0, False)):
        res = fit(residuals(k), ["theta"], [1.0], log_scale=False, sigma=sigma, max_rel_halfwidth=None)
        th, q = res.estimate[0], 1.959963984540054
        s = np.sqrt(res.covariance[0, 0]) if res.identifiable[0] else None
        if widened:
            assert res.identifiable[0], res.reason
            S0 = float(residuals(k)(res.estimate) @ residuals(k)(res.estimate))
            rise = float(residuals(k)([res.ci_low[0]]) @ residuals(k)([res.ci_low[0]])) - S0
            assert rise == pytest.approx(q ** 2 * sigma ** 2, rel=1e-4)          # the widened end: the target rise
            assert th - res.ci_low[0] > 1.5 * q * s                               # well beyond the Jacobian end
            assert res.ci_high[0] - th == pytest.approx(q * s, rel=1e-9)          # the other end unchanged
        else:
            assert not res.identifiable[0] and "nonlinear" in res.reason[0]       # saturates below the target


def test_a_weak_parameter_moving_one_for_one_along_a_symmetry_is_flagged():
    # y = a b x + b / c: (a, b, c) -> (a k, b / k, c / k) leaves y unchanged (ln moves 1, -1, -1).  c's column
    # (b/c = 0.016 per sample against a b x ~ 1.5) is weak: in the column-normalised metric its share of the
    # null direction is ~0.005 (under NULL_TOL; the old rule reported c identifiable), in ln(theta) it is
    # 1/sqrt(3) like the others.  Start at the least-squares solution (the solver then stays there, where c's
    # column is weak).
    rng = np.random.default_rng(0)
    x = np.linspace(0.0, 1.0, 200)
    y = 3.0 * x + 0.015 + 0.01 * rng.standard_normal(x.size)
    p, q = np.linalg.lstsq(np.column_stack([x, np.ones_like(x)]), y, rcond=None)[0]
    f = fit(lambda th: y - (th[0] * th[1] * x + th[1] / th[2]), ["a", "b", "c"], [2.0, p / 2.0, p / 2.0 / q])
    assert not f.identifiable.any(), f.table()
    assert "only a combination with a, b" in f.reason[2]
    np.testing.assert_allclose([f["a"] * f["b"], f["b"] / f["c"]], [p, q], rtol=1e-6)   # what is determined
    # the column-normalised share of c really is small here: the case the ln rule exists for
    J = np.column_stack([f["a"] * f["b"] * x, f["a"] * f["b"] * x + f["b"] / f["c"], -f["b"] / f["c"] + 0 * x])
    Jn = J / np.linalg.norm(J, axis=0)
    v = np.linalg.svd(Jn)[2][-1]
    assert abs(v[2]) < 0.01 and abs(v[0]) > 0.5


def test_compare_starts_flags_what_an_equally_good_start_moves():
    # y = a^2 x + c: a and -a fit equally well (two separate minima: the local rule cannot see it); c is determined
    from model.identification.powertrain_fit import compare_starts

    rng = np.random.default_rng(4)
    x = np.linspace(0.0, 1.0, 80)
    y = 4.0 * x + 1.0 + 0.05 * rng.standard_normal(x.size)
    fits = [fit(lambda th: y - th[0] ** 2 * x - th[1], ["a", "c"], [s, 0.5], log_scale=False) for s in (1.0, -1.0)]
    assert all(f.identifiable.all() for f in fits)                       # each start alone: confident
    assert fits[0]["a"] == pytest.approx(-fits[1]["a"], rel=1e-6) and fits[0]["a"] == pytest.approx(2.0, rel=0.05)
    best, f = compare_starts(fits, 0.95, sigma_known=False)
    assert best == 0
    assert list(f.identifiable) == [False, True]
    assert "start 1 ends at" in f.reason[0] and np.isnan(f.ci_low[0]) and np.isnan(f.covariance[0]).all()
    np.testing.assert_array_equal(f.ci_low[1:], fits[0].ci_low[1:])
    # a start that ends at a clearly worse local minimum is not evidence: a prior-like row 0.1 (a - 2) makes -a
    # cost (0.1 * 4)^2 = 0.16 more, against q^2 s^2 ~ 0.01
    prior = [fit(lambda th: np.append(y - th[0] ** 2 * x - th[1], 0.1 * (th[0] - 2.0)), ["a", "c"], [s, 0.5],
                 log_scale=False) for s in (1.0, -1.0)]
    cost = [float(f.residuals @ f.residuals) for f in prior]
    assert prior[1]["a"] < 0 < prior[0]["a"] and cost[1] - cost[0] > 0.1
    best, g = compare_starts(prior, 0.95, sigma_known=False)
    assert best == 0 and g.identifiable.all()
    best, g = compare_starts(prior[::-1], 0.95, sigma_known=False)          # the better one is found second
    assert best == 1 and g.identifiable.all() and g["a"] == prior[0]["a"]
