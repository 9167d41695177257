"""Nonlinear least-squares parameter identification with Jacobian-based intervals and an identifiability verdict.

:func:`fit` takes a residual function ``residuals(theta) -> r`` (``theta`` in physical units, ``r`` a 1-D
vector the caller has already weighted, e.g. ``(y_measured - y_model) / sigma_signal``) and returns a
:class:`Fit`: the estimate, standard errors, confidence intervals at ``level`` and, per parameter, whether the
data determine it at all.  No file I/O here; :mod:`studies.identify` is the command-line front end.

Method (judgement calls, also in docs/identification.md)
---------------------------------------------------------
* **Search coordinates.**  A parameter with ``log_scale`` true (default: all; the physical parameters are
  positive) is searched as ``z = ln(theta)``: the solver's steps are relative, bounds ``lower >= 0`` map to
  ``ln(lower)`` (``-inf`` for 0), and the interval ``exp(z +- q s_z)`` stays positive.  ``log_scale`` may be a
  sequence of bools (one per parameter) for parameters that can be zero or negative (OCV coefficients, offsets).
  The solver is ``scipy.optimize.least_squares`` (defaults ``method="trf"``, 2-point Jacobian; every keyword
  the caller passes is forwarded).
* **Jacobian at the solution.**  Recomputed by central differences in the search coordinates (step
  ``eps**(1/3) * max(|z|, 1)`` for log parameters -- i.e. a relative step of 6e-6 to 6e-5 at the paper's values -- and
  ``eps**(1/3) * max(|z|, |z0|)`` (1 if both are 0) for linear ones): more accurate than the solver's
  forward-difference Jacobian, at ``2 n`` extra residual evaluations (``jacobian="solver"`` takes the solver's
  own instead: a cheaper, less accurate first pass).
* **Covariance.**  ``C_z = s^2 (J^T J)^+`` with ``s^2 = sum(r^2) / dof`` (``dof = len(r) - n``) when
  ``sigma`` is None, else ``s^2 = sigma**2`` (the residuals' known standard deviation, 1 if the caller
  already divided by each sensor's sigma).  The pseudo-inverse is taken on the column-normalised Jacobian with
  the directions below the rank tolerance dropped (below).  Physical covariance by the delta method,
  ``C = D C_z D`` with ``D = diag(theta)`` for log parameters (1 for linear ones); ``std = sqrt(diag(C))``.
* **Intervals.**  Quantile ``q`` of Student's t with ``dof`` degrees of freedom when ``s^2`` is estimated
  (``sigma`` None), of the normal distribution when ``sigma`` is given; ``theta +- q std`` for linear
  parameters (the textbook regression interval), ``exp(z +- q s_z)`` for log parameters.
* **Identifiability** (a parameter is reported identifiable only if all of these hold; ``reason`` says which
  failed, and ``std``, ``ci_low``, ``ci_high`` and its covariance row/column are NaN otherwise):

  1. *structural / collinearity rule*: normalise each Jacobian column to unit length (this makes the test
     independent of units and of log/linear coordinates); singular values ``s_k`` of that matrix with
     ``s_k <= rank_rtol * s_max`` (default ``1e-6``) span the unidentifiable directions.  A parameter whose unit
     vector has a component of norm above ``null_tol`` (default 0.01) in that null space is not identifiable
     (e.g. two parameters of which only the product matters: each has component ``1/sqrt 2``).  A column that
     is exactly zero (the residuals do not depend on the parameter) is in the null space.
     *In ln(theta)* too (1b, issue 18): a log parameter whose row of the null space mapped to ``d ln(theta)``
     and orthonormalised (:func:`_ln_null_basis`) has norm above ``null_tol`` is flagged as well.  The
     column-normalised share measures a move in units of the parameter's own resolution, so a parameter with a
     weak column that moves one-for-one with the others along an exact symmetry has a tiny share there (the
     unified model's ``(Rs, Rth, Ra, La, Kt) x k, Cth / k`` from ``wm`` alone: ``Cth`` 0.005) but ``1/sqrt 6``
     in ``ln(theta)``.  Weak directions above the rank tolerance stay in the covariance, where their noise-scaled
     extent widens the interval of every parameter moving along them (rule 2 judges that);
  2. *practical rule*: the relative half-width of its interval, ``(ci_high - ci_low) / (2 |estimate|)``, is at
     most ``max_rel_halfwidth`` (default 0.5, i.e. the data pin the parameter to within +-50 % at ``level``);
     ``None`` switches this rule off, a sequence sets it per parameter (``None``/NaN entries: off), e.g. for
     a linear parameter whose true value may be 0 or a nuisance parameter such as an initial state;
  3. the solver converged (``success``) and the parameter is not at an active bound (the Jacobian interval
     assumes an interior minimum);
  4. *linearisation rule*: the Jacobian interval is only as good as the quadratic model of the cost over it.
     Along the linearised profile direction of the parameter, ``d = q C_z e_i / sqrt(C_z,ii)`` (the parameter
     moved to an end of its interval, the others to their conditional optimum), that model predicts a rise of
     the sum of squares of exactly ``q^2 s^2``; the actual rise is computed at both ends (2 residual
     evaluations per parameter) and their ratio to the prediction, ``linearity``, must lie within
     ``[1/linearity_tol, linearity_tol]`` (default 2).  This catches a minimum on a curved valley where the
     local Jacobian looks confident but the data do not determine the parameter (e.g. an RC time constant
     fitted to noise in a window much shorter than it); ``check_linearity=False`` skips it.
     A ratio *below* ``1/linearity_tol`` at an end that the bounds do not cut short means the cost rises
     less than predicted there: the interval is wider on that side, not undetermined.  That end is then
     moved out along the same direction to where the actual rise reaches ``q^2 s^2`` (bracketed by doubling
     up to :data:`WIDEN_MAX` times the Jacobian step, then Brent's method), and rule 2 is applied to the
     widened interval; only if the rise stays below ``q^2 s^2`` that far (or a bound comes first) is the
     parameter flagged.  (The two-pair battery fit has such parameters: ratio ~0.4, a 5 % Jacobian
     half-width widened to ~8 %.)  A ratio above ``linearity_tol`` is always flagged.

These rules are local (one minimum and its neighbourhood): two separate minima of equal depth are not detected
here; :func:`model.identification.powertrain_fit.compare_starts` (``fit_powertrain(starts=N)``) is the multi-start check.

The powertrain layer (:mod:`model.identification.powertrain_fit`: ``fit_powertrain``, ``predict``, ``initial_state``; also
reachable as ``model.identification.identify.<name>``) turns the unified model
into such a residual function: ``model.unified`` simulated by ``model.core.simulate`` (exact zero-order hold of the
logged inputs), each signal divided by its noise level, physical parameters searched within
``SEARCH_DECADES`` = 3 decades either side of the start (a parameter that ends at that bound is reported as
such), a trial point where the model cannot be evaluated (no equilibrium) answered with a large residual
(``PENALTY``) so that the solver rejects it.
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np
import scipy.optimize
import scipy.stats

from .result import Fit

__all__ = ["Fit", "fit", "RANK_RTOL", "NULL_TOL", "MAX_REL_HALFWIDTH"]

#: Rule 4: how far (in Jacobian interval steps) an end is moved out where the cost rises less than predicted.
WIDEN_MAX = 16.0
#: Defaults of the identifiability rule (see the module docstring).
RANK_RTOL, NULL_TOL, MAX_REL_HALFWIDTH, LINEARITY_TOL = 1e-6, 0.01, 0.5, 2.0
#: Rule 1's reason: j is named beside i when their projections onto the null space correlate above this.
PARTNER_CORR = 0.1


def _as_vector(value, n: int, what: str, default: float) -> np.ndarray:
    if value is None:
        return np.full(n, default, dtype=float)
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{what}: expected {n} values (one per parameter), got shape {arr.shape}")
    return arr.astype(float)


def _ln_null_basis(V0: np.ndarray, inv_norm: np.ndarray, logs: np.ndarray, null_tol: float) -> np.ndarray:
    """An orthonormal basis, in ``ln(theta)`` of the log parameters, of the numerical null space (rule 1b).

    ``V0``: the null directions as unit vectors of the column-normalised coordinates (columns), ``inv_norm``:
    1 / the Jacobian's column norms (0 for a zero column).  A direction's move in the search coordinates is
    ``V0[:, k] * inv_norm``; its log-parameter rows are ``d ln(theta)``.  Only directions whose normalised
    log part exceeds ``null_tol`` count (a direction of linear parameters alone, or its rounding leakage into
    the log rows, is rule 1a's).  Rows of linear parameters are 0.  The squared row norms are each log
    parameter's share of the null space in relative terms: 1/m for each of m parameters in one symmetry.
    """
    n = V0.shape[0]
    out = np.zeros((n, 0))
    if V0.shape[1] == 0 or not logs.any():
        return out
    D = V0 * inv_norm[:, None]
    cols = [D[:, k] * logs for k in range(V0.shape[1]) if np.linalg.norm(V0[logs, k]) > null_tol]
    cols = [c / np.linalg.norm(c) for c in cols if np.linalg.norm(c) > 0]
    if not cols:
        return out
    U, sv, _ = np.linalg.svd(np.column_stack(cols), full_matrices=False)
    return U[:, sv > 1e-6 * sv.max()]


def fit(residuals: Callable[[np.ndarray], np.ndarray], names: Sequence[str], x0, lower=None, upper=None, *,
        level: float = 0.95, sigma: float | None = None, log_scale=True,
        rank_rtol: float = RANK_RTOL, null_tol: float = NULL_TOL,
        max_rel_halfwidth=MAX_REL_HALFWIDTH, check_linearity: bool = True, linearity_tol: float = LINEARITY_TOL,
        jacobian: str = "central",
        **least_squares_kwargs) -> Fit:
    """Least-squares estimate of ``names`` from ``residuals(theta)`` with intervals and identifiability.

    ``residuals(theta: ndarray in physical units) -> 1-D residual vector (already weighted by the caller)``.
    ``x0``, ``lower``, ``upper``: start and bounds in physical units (defaults: 0 for log parameters, else
    ``-inf``; ``+inf``).  ``sigma``: the known standard deviation of the residuals (None: estimated from them).
    ``log_scale``: bool or one bool per parameter.  Other keywords go to ``scipy.optimize.least_squares``.
    Method, interval and identifiability rule: see the module docstring.
    """
    names = tuple(str(n) for n in names)
    n = len(names)
    if n == 0:
        raise ValueError("names: at least one parameter to fit")
    if len(set(names)) != n:
        raise ValueError(f"names: duplicated parameter names in {names}")
    if not 0.0 < level < 1.0:
        raise ValueError(f"level={level}: must be in (0, 1)")
    if sigma is not None and not (np.isfinite(sigma) and sigma > 0):
        raise ValueError(f"sigma={sigma}: must be a positive finite number or None")
    x0 = _as_vector(x0, n, "x0", np.nan)
    logs = np.broadcast_to(np.asarray(log_scale, dtype=bool), (n,)).copy()
    lo = _as_vector(lower, n, "lower", np.nan)
    lo = np.where(np.isnan(lo), np.where(logs, 0.0, -np.inf), lo)
    hi = _as_vector(upper, n, "upper", np.inf)
    for i, name in enumerate(names):
        if not np.isfinite(x0[i]):
            raise ValueError(f"x0[{name}]={x0[i]}: must be finite")
        if logs[i] and (x0[i] <= 0 or lo[i] < 0):
            raise ValueError(f"{name}: log_scale needs a positive start and lower >= 0 (x0={x0[i]}, "
                             f"lower={lo[i]}); pass log_scale=False for this parameter")
        if not lo[i] <= x0[i] <= hi[i] or lo[i] >= hi[i]:
            raise ValueError(f"{name}: start {x0[i]} not within bounds [{lo[i]}, {hi[i]}]")

    def to_theta(z):
        return np.where(logs, np.exp(np.where(logs, z, 0.0)), z)

    with np.errstate(divide="ignore"):
        z0 = np.where(logs, np.log(np.where(logs, x0, 1.0)), x0)
        zlo = np.where(logs, np.log(np.where(logs, lo, 1.0)), lo)
        zhi = np.where(logs, np.log(np.where(logs, hi, 1.0)), hi)
    # least_squares wants a strictly feasible start
    z0 = np.clip(z0, np.nextafter(zlo, np.inf), np.nextafter(zhi, -np.inf))

    nfev = 0

    def fun(z):
        nonlocal nfev
        nfev += 1
        r = np.asarray(residuals(to_theta(z)), dtype=float)
        if r.ndim != 1:
            raise ValueError(f"residuals must return a 1-D vector, got shape {r.shape}")
        return r

    r0 = fun(z0)
    if not np.all(np.isfinite(r0)):
        raise ValueError(f"residuals at the start x0={dict(zip(names, x0))} are not all finite")
    m = r0.size
    dof = m - n
    if sigma is None and dof < 1:
        raise ValueError(f"{m} residuals for {n} parameters: need more residuals than parameters to estimate "
                         "the residual variance (or pass sigma)")

    res = scipy.optimize.least_squares(fun, z0, bounds=(zlo, zhi), **least_squares_kwargs)
    z = np.asarray(res.x, dtype=float)
    theta = to_theta(z)
    r = fun(z)

    # central-difference Jacobian in the search coordinates (jacobian="solver": the solver's own, cheaper)
    h = np.cbrt(np.finfo(float).eps) * np.where(logs, np.maximum(np.abs(z), 1.0),
                                                 np.maximum(np.abs(z), np.abs(z0)))
    h = np.where(h == 0.0, np.cbrt(np.finfo(float).eps), h)
    if jacobian == "solver" and not callable(least_squares_kwargs.get("jac")) and \
            least_squares_kwargs.get("loss", "linear") == "linear":
        J = np.asarray(res.jac, dtype=float)
    elif jacobian in ("central", "solver"):
        J = np.empty((m, n))
        for i in range(n):
            zp, zm = z.copy(), z.copy()
            # stay within the bounds (one-sided at an active bound)
            up = min(z[i] + h[i], zhi[i])
            dn = max(z[i] - h[i], zlo[i])
            zp[i], zm[i] = up, dn
            J[:, i] = (fun(zp) - fun(zm)) / (up - dn)
    else:
        raise ValueError(f"jacobian = {jacobian!r}: must be 'central' or 'solver'")

    s2 = float(sigma) ** 2 if sigma is not None else float(r @ r) / dof
    q = (scipy.stats.t.ppf(0.5 + level / 2, dof) if sigma is None else scipy.stats.norm.ppf(0.5 + level / 2))

    # rule 1: collinearity on the column-normalised Jacobian
    norms = np.linalg.norm(J, axis=0)
    finite_cols = np.all(np.isfinite(J), axis=0)
    zero = (norms == 0.0) | ~finite_cols
    Jn = np.where(zero, 0.0, J / np.where(zero, 1.0, norms))
    if m < n:                                    # zero rows add no information and give n singular values
        Jn = np.vstack([Jn, np.zeros((n - m, n))])
    _, sv_full, Vt = np.linalg.svd(Jn, full_matrices=False)     # thin: never an m x m matrix
    smax = sv_full.max() if sv_full.size else 0.0
    keep = sv_full > rank_rtol * smax if smax > 0 else np.zeros(n, bool)
    V = Vt.T                                     # columns: right singular vectors
    null_comp = np.sqrt(np.sum(V[:, ~keep] ** 2, axis=1))
    inv_norm = np.where(zero, 0.0, 1.0 / np.where(zero, 1.0, norms))
    Dln = _ln_null_basis(V[:, ~keep], inv_norm, logs, null_tol)     # the null space in ln(theta), orthonormal
    ln_comp = np.sqrt(np.sum(Dln ** 2, axis=1))
    structural = (null_comp > null_tol) | (ln_comp > null_tol) | zero
    P_null, P_ln = V[:, ~keep] @ V[:, ~keep].T, Dln @ Dln.T
    # covariance from the kept directions: Cz = s2 * Dn^-1 V_k S_k^-2 V_k^T Dn^-1
    Vk, Sk = V[:, keep], sv_full[keep]
    Cn = (Vk / Sk ** 2) @ Vk.T
    Cz = s2 * Cn * np.outer(inv_norm, inv_norm)
    sz = np.sqrt(np.clip(np.diag(Cz), 0.0, None))
    sz = np.where(structural, np.inf, sz)

    scale = np.where(logs, theta, 1.0)           # delta method d theta / d z
    with np.errstate(invalid="ignore", over="ignore"):
        cov = Cz * np.outer(scale, scale)
        std = np.where(structural, np.inf, np.abs(scale) * sz)
        ci_low = np.where(logs, theta * np.exp(-q * sz), theta - q * sz)
        ci_high = np.where(logs, theta * np.exp(q * sz), theta + q * sz)
        rel_hw = np.where(structural, np.inf, (ci_high - ci_low) / (2.0 * np.abs(theta)))
    rel_hw = np.where(np.isnan(rel_hw), np.inf, rel_hw)

    if max_rel_halfwidth is None:
        rel_limit = np.full(n, np.nan)
    else:
        rel_limit = np.array([np.nan if v is None else float(v) for v in
                              np.broadcast_to(np.asarray(max_rel_halfwidth, dtype=object), (n,))])
    active = np.asarray(res.active_mask, dtype=int) != 0
    reasons = []
    for i in range(n):
        why = []
        if zero[i]:
            why.append("residuals do not depend on it")
        elif structural[i]:
            # partners: the projections of e_i and e_j onto the null space are correlated (either metric;
            # independent of the basis the SVD happens to return)
            partners = [names[j] for j in range(n) if j != i and structural[j]
                        and any(abs(P[i, j]) > PARTNER_CORR * np.sqrt(P[i, i] * P[j, j]) for P in (P_null, P_ln))]
            why.append("only a combination with " + ", ".join(partners) + " is determined" if partners
                       else "collinear with other parameters")
        elif np.isfinite(rel_limit[i]) and not rel_hw[i] <= rel_limit[i]:
            why.append(f"interval half-width {rel_hw[i]:.3g} x the estimate > {rel_limit[i]:g}" if np.isfinite(rel_hw[i])
                       else f"interval unbounded (its half-width overflows; the limit is {rel_limit[i]:g} x the estimate)")
        if active[i]:
            why.append("at a bound")
        if not res.success:
            why.append("solver did not converge")
        reasons.append("; ".join(why))

    # rule 4: the linearisation must hold over the interval.  Along the linearised profile direction of
    # parameter i, d = q Cz e_i / sqrt(Cz_ii) (z_i moves to its interval end, the others to their conditional
    # optimum), the quadratic model predicts a rise of the sum of squares of exactly q^2 s^2; the actual rise
    # at both ends, divided by that, is `linearity` (1 for a model linear in z).
    linearity = np.full(n, np.nan)
    if check_linearity:
        S0 = float(r @ r)
        target = q ** 2 * s2

        def rise_at(step, alpha):
            ri = fun(z + alpha * step)
            return float(ri @ ri) - S0 if np.all(np.isfinite(ri)) else np.inf

        for i in range(n):
            if reasons[i] or not Cz[i, i] > 0:
                continue
            d = q * Cz[:, i] / np.sqrt(Cz[i, i])
            ratios, ends = [], {}
            for sign in (1.0, -1.0):
                step = sign * d
                room = np.where(step > 0, (zhi - z) / np.where(step > 0, step, 1.0),
                                np.where(step < 0, (zlo - z) / np.where(step < 0, step, 1.0), np.inf))
                reach = 0.999 * float(np.min(room))
                alpha = min(1.0, reach)
                if not alpha > 0:
                    continue
                rise = rise_at(step, alpha)
                ratio = rise / (alpha ** 2 * target)
                if alpha == 1.0 and 0 <= ratio < 1.0 / linearity_tol:
                    # the cost rises too little: the interval is wider on this side; find its end
                    lo_a, hi_a = 1.0, None
                    while lo_a < min(WIDEN_MAX, reach):
                        a = min(2.0 * lo_a, WIDEN_MAX, reach)
                        if rise_at(step, a) >= target:
                            hi_a = a
                            break
                        lo_a = a
                    if hi_a is not None:
                        a_end = scipy.optimize.brentq(lambda a: rise_at(step, a) - target, lo_a, hi_a, xtol=1e-6)
                        ends[sign] = float(z[i] + a_end * step[i])
                        continue                         # this side is settled: its ratio does not count
                ratios.append(ratio)
            if ratios:
                worst = max(ratios, key=lambda v: abs(np.log(v)) if v > 0 else np.inf)
                linearity[i] = worst
                if not (1.0 / linearity_tol <= worst <= linearity_tol):
                    rise = f"{worst:.3g} x" if np.isfinite(worst) else "without bound over"
                    reasons[i] = (f"nonlinear over its interval: the cost rises {rise} the linear "
                                  f"prediction at an end (allowed 1/{linearity_tol:g} to {linearity_tol:g})")
                    continue
            if ends:                                     # widened interval: rule 2 on it
                zl = min(ends.get(-1.0, z[i] - q * sz[i]), ends.get(1.0, z[i] + q * sz[i]))
                zh = max(ends.get(-1.0, z[i] - q * sz[i]), ends.get(1.0, z[i] + q * sz[i]))
                ci_low[i], ci_high[i] = (np.exp(zl), np.exp(zh)) if logs[i] else (zl, zh)
                rel_hw[i] = (ci_high[i] - ci_low[i]) / (2.0 * abs(theta[i]))
                if np.isfinite(rel_limit[i]) and not rel_hw[i] <= rel_limit[i]:
                    reasons[i] = (f"interval half-width {rel_hw[i]:.3g} x the estimate > {rel_limit[i]:g} "
                                  "(widened along its profile, where the cost rises less than predicted)")
    ident = np.array([w == "" for w in reasons], dtype=bool)

    nanmask = ~ident
    std = np.where(nanmask, np.nan, std)
    ci_low = np.where(nanmask, np.nan, ci_low)
    ci_high = np.where(nanmask, np.nan, ci_high)
    cov = cov.copy()
    cov[nanmask, :] = np.nan
    cov[:, nanmask] = np.nan
    return Fit(names=names, estimate=theta, std=std, ci_low=ci_low, ci_high=ci_high, identifiable=ident,
               covariance=cov, residual_rms=float(np.sqrt(np.mean(r ** 2))), dof=int(dof), level=float(level),
               success=bool(res.success), message=str(res.message), nfev=int(nfev),
               rel_halfwidth=rel_hw, reason=tuple(reasons), singular_values=sv_full, residuals=r,
               linearity=linearity, jacobian=J, log_scale=logs)
