"""The unified powertrain model as a residual function for :func:`model.identification.identify.fit`.

:func:`fit_powertrain` estimates the unified model's parameters (:data:`PARAMETERS`) and nuisance
parameters (:data:`NUISANCE`: the initial SOC, and with ``initial="free"`` the initial states) from
measured signals (:data:`SIGNALS`) under logged inputs ``Voc`` and ``T_load``; :func:`predict` simulates
the signals for a parameter set; :func:`initial_state` the start.  Used by :mod:`studies.identify` (the
command line) and :mod:`studies.identification` (the study); the method is in ``docs/identification.md``.
Its names are also reachable as ``model.identification.identify.<name>``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import scipy.stats

from .identify import MAX_REL_HALFWIDTH, Fit, fit

__all__ = ['PARAMETERS', 'SIGNALS', 'SOC0', 'FREE_STATES', 'NUISANCE', 'INITIAL', 'SEARCH_DECADES', 'PENALTY', 'START_FACTOR', 'BETTER_BY', 'default_parameters', 'start_values', 'compare_starts', 'noise_scale', 'initial_state', 'predict', 'PowertrainFit', 'fit_powertrain']


#: Parameters of the unified model that :func:`fit_powertrain` can estimate (``Voc`` is an input, not estimated).
PARAMETERS = ("Rs", "Rth", "Cth", "Ra", "La", "Kt", "Kv", "Jeq", "Beq", "Qnom_Ah")
#: Measurable signals (outputs of ``model.unified(p, formulation, extended=True)``) and their CSV columns.
SIGNALS = {"Vterm": "Vterm_V", "ia": "ia_A", "wm": "wm_rad_s", "SOC": "SOC"}
#: Nuisance parameters estimated beside the physical ones: the initial SOC (when SOC is measured) and, with
#: ``initial="free"``, the initial states ``Vc`` (in the formulation's convention), ``ia`` and ``wm``.
SOC0 = "SOC0"
FREE_STATES = {"Vc0": "Vc", "ia0": "ia", "wm0": "wm"}
NUISANCE = (SOC0, *FREE_STATES)
#: How the initial state is chosen (:func:`initial_state`).
INITIAL = ("equilibrium", "free")
#: The search box of :func:`fit_powertrain`: this many decades either side of the start.
SEARCH_DECADES = 3.0
#: The residual returned where the model cannot be evaluated (no equilibrium, overflow): the step is rejected.
PENALTY = 1e8
#: ``fit_powertrain(starts=N)``: each further start moves every estimated physical parameter by this factor
#: (:func:`start_values`).
START_FACTOR = 1.5
#: A further start replaces the first one only if its cost is lower by more than this many noise variances.
BETTER_BY = 1e-3


def start_values(x0, j: int) -> np.ndarray:
    """Start ``j`` of a multi-start fit from the values ``x0`` (one per estimated physical parameter).

    ``j = 0``: ``x0``; ``j = 1``: every value divided by :data:`START_FACTOR`; ``j >= 2``: value ``i``
    times ``START_FACTOR ** s``, ``s = +1`` if bit ``j - 2`` of ``i`` is 0 else ``-1`` (alternating, then in
    pairs, fours, ...: starts that differ from each other in every direction, deterministic).
    """
    x0 = np.asarray(x0, float)
    if j == 0:
        return x0.copy()
    if j == 1:
        return x0 / START_FACTOR
    signs = np.where((np.arange(x0.size) >> (j - 2)) % 2 == 0, 1.0, -1.0)
    return x0 * START_FACTOR ** signs


def default_parameters(signals) -> tuple[str, ...]:
    """The default unknowns: every battery and drivetrain parameter but ``Voc``; ``Qnom_Ah`` only when SOC is
    measured (nothing else depends on it)."""
    return tuple(n for n in PARAMETERS if n != "Qnom_Ah" or "SOC" in signals)


def noise_scale(y: np.ndarray) -> float:
    """A model-free estimate of the white-noise standard deviation of a sampled signal: the median absolute
    deviation of its second differences over ``0.6745 sqrt(6)`` (the second difference of white noise has
    variance ``6 sigma^2``; the median ignores the samples at steps).  Only the first pass's weights
    (:func:`fit_powertrain`)."""
    y = np.asarray(y, float)
    if y.size < 3:
        return float("nan")
    d2 = y[2:] - 2.0 * y[1:-1] + y[:-2]
    return float(np.median(np.abs(d2 - np.median(d2))) / (0.6744897501960817 * np.sqrt(6.0)))


#: The unified model's outputs, in the order of ``model.unified(p, formulation, extended=True)``.
_OUTPUTS = ("Vc", "ia", "wm", "SOC", "Vterm", "Te")


def _values(p) -> dict:
    """``{symbol: value}`` of the battery and drivetrain parameters of a ``model.Parameters`` (or such a mapping)."""
    if isinstance(p, dict):
        return p
    return {**p.battery.to_mapping(), **p.drivetrain.to_mapping()}


def _system(p, formulation: str):
    """``model.unified(p, formulation, extended=True)`` as a plain ``StateSpace``, built by the subsystems'
    matrix builders (:func:`model.analysis.sweeps.unified_batch` on a batch of one: the same equations and wiring,
    ~10x faster than the composition, which matters at hundreds of evaluations per fit; equal to
    ``model.unified`` to rounding, tested)."""
    from ..analysis.sweeps import unified_batch
    from ..core.statespace import INPUTS, STATES
    from ..core.system import linear

    A, B, C, D = unified_batch({k: np.array([float(v)]) for k, v in _values(p).items()}, formulation, _OUTPUTS)
    return linear(A[..., 0], B[..., 0], C[..., 0], D[..., 0], states=STATES, inputs=INPUTS, outputs=_OUTPUTS,
                  name=f"unified_{formulation}")


def initial_state(p, u0, formulation: str = "paper", soc0: float | None = None, free: dict | None = None,
                  sys=None):
    """The initial state ``[Vc, ia, wm, SOC]`` for the first inputs ``u0 = [Voc, T_load]``.

    ``free`` None: the equilibrium at ``u0`` (:func:`model.equilibrium`: the drive settled at ``T_load[0]``,
    the RC pair at rest for that current).  ``free = {"Vc0": .., "ia0": .., "wm0": ..}``: those values (a
    window cut out of a longer record, where the states carry the history before it).  SOC at ``soc0``
    (default ``p.initial_state.SOC``).  ``sys``: the system of ``p`` if the caller has it.
    """
    from ..core.equilibria import equilibrium

    sys = _system(p, formulation) if sys is None else sys
    if soc0 is None and isinstance(p, dict):
        raise ValueError("soc0: needed when p is a mapping of values")
    soc = p.initial_state.SOC if soc0 is None else float(soc0)
    if free is None:
        x0, _ = equilibrium(sys, np.asarray(u0, float), {"SOC": soc})
        return x0
    names = list(sys.state_labels)
    x = np.zeros(len(names))
    for key, state in FREE_STATES.items():
        x[names.index(state)] = float(free[key])
    x[names.index("SOC")] = soc
    return x


def predict(p, t, Voc, T_load, signals, formulation: str = "paper", soc0: float | None = None,
            free: dict | None = None) -> dict:
    """The model's ``signals`` (names of :data:`SIGNALS`) at the samples ``t`` for the logged inputs.

    Inputs are held constant from one sample to the next (``u[k]`` on ``[t[k], t[k+1])``: exact zero-order
    hold, :func:`model.simulate`); initial state from :func:`initial_state`.
    """
    from ..core.simulate import simulate

    sys = _system(p, formulation)
    u = np.column_stack([np.broadcast_to(np.asarray(Voc, float), np.shape(t)),
                         np.broadcast_to(np.asarray(T_load, float), np.shape(t))])
    sim = simulate(sys, t, u, initial_state(p, u[0], formulation, soc0, free, sys=sys))
    return {s: np.asarray(sim[s]) for s in signals}


@dataclass(frozen=True)
class PowertrainFit:
    """:func:`fit_powertrain`'s result: the :class:`Fit` (physical parameters, then the nuisance ones), the
    fitted parameter set, the per-signal noise levels used as weights and the model's signals at the estimate."""

    fit: Fit
    parameters: object                 # model.Parameters at the estimate
    sigma: dict                        # signal -> standard deviation used as its weight [signal unit]
    sigma_source: str                  # "given" | "estimated"
    predicted: dict                    # signal -> model output at the estimate
    soc0: float
    free: dict | None                  # the estimated initial states (initial="free"), else None
    formulation: str
    initial: str
    #: one row per start (:func:`start_values`): the estimate it ended at (all of ``fit.names``) ...
    start_estimates: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    #: ... and its sum of squared weighted residuals (the same weights for every start)
    start_costs: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: the start whose fit is reported (the lowest cost; the first unless another is lower by BETTER_BY s^2)
    best_start: int = 0


def _flag(f: Fit, flags: dict) -> Fit:
    """``f`` with the parameters ``{index: reason}`` reported not identifiable (blank interval, std and
    covariance row/column; the reason appended)."""
    if not flags:
        return f
    idx = np.array(sorted(flags))
    ident = f.identifiable.copy()
    ident[idx] = False
    std, lo, hi, cov = (np.array(a, float, copy=True) for a in (f.std, f.ci_low, f.ci_high, f.covariance))
    std[idx] = lo[idx] = hi[idx] = np.nan
    cov[idx, :] = np.nan
    cov[:, idx] = np.nan
    reason = list(f.reason)
    for i, why in flags.items():
        reason[i] = "; ".join(r for r in (reason[i], why) if r)
    return replace(f, identifiable=ident, std=std, ci_low=lo, ci_high=hi, covariance=cov, reason=tuple(reason))


def compare_starts(fits, level: float, sigma_known: bool) -> tuple[int, Fit]:
    """The multi-start verdict: ``(best, fit)``, ``fit`` being ``fits[best]`` with the parameters flagged
    that another start moves outside their interval at an equally good cost.

    ``fits``: :class:`Fit` of the same residual function from different starts.  The best is the lowest
    cost, the first unless another is lower by more than ``BETTER_BY s^2``.  Another start is *equally
    good* when its cost exceeds the best one by at most ``q^2 s^2`` (the rise that defines the interval:
    ``s^2 = 1`` when ``sigma_known``, else the best fit's residual variance; ``q`` the quantile at ``level``);
    each parameter identifiable in the best fit whose estimate from an equally good start lies outside its
    interval is flagged: the data leave it undetermined along a direction the local (Jacobian) rule missed.
    A start that ends at a clearly higher cost found another local minimum: no flag (its cost is reported).
    """
    costs = np.array([float(f.residuals @ f.residuals) for f in fits])
    ref = fits[0]
    s2 = 1.0 if sigma_known else costs[0] / ref.dof
    best = 0
    j = int(np.argmin(costs))
    if costs[j] < costs[0] - BETTER_BY * s2:
        best = j
    f = fits[best]
    s2 = 1.0 if sigma_known else costs[best] / f.dof
    q = scipy.stats.norm.ppf(0.5 + level / 2) if sigma_known else scipy.stats.t.ppf(0.5 + level / 2, f.dof)
    flags = {}
    for k, other in enumerate(fits):
        if k == best or costs[k] - costs[best] > q ** 2 * s2:
            continue
        for i in np.flatnonzero(f.identifiable):
            v = other.estimate[i]
            if not f.ci_low[i] <= v <= f.ci_high[i]:
                flags.setdefault(int(i), f"start {k} ends at {v:.4g}, outside the interval "
                                         f"[{f.ci_low[i]:.4g}, {f.ci_high[i]:.4g}], at a cost within q^2 s^2 "
                                         f"of the best (start {best})")
    return best, _flag(f, flags)


def fit_powertrain(p0, t, Voc, T_load, measured: dict, params=None, *, formulation: str = "paper",
                   initial: str = "equilibrium", sigma: dict | None = None, level: float = 0.95,
                   reweight: bool = True, starts: int = 1, **kwargs) -> PowertrainFit:
    """Estimate ``params`` (default :func:`default_parameters`) of the unified model from ``measured``
    (``{signal: samples}``, signals of :data:`SIGNALS`) for the logged inputs ``Voc``, ``T_load`` at ``t``.

    ``p0`` supplies the start of the search and every parameter not estimated.  Residuals are
    ``(measured - model) / sigma_signal`` stacked over the signals, so signals of different units count by
    their noise: with ``sigma`` given (``{signal: std}``, e.g. sensor specifications) those are the weights and
    the intervals take them as known (normal quantile); otherwise a first fit weighs each signal by
    :func:`noise_scale`, a second one (``reweight``) by the RMS of its own residuals at the first estimate,
    and the intervals scale by the residual variance (Student t).  Nuisance parameters, estimated and reported
    after the physical ones (no relative-width rule): ``SOC0`` when SOC is measured, ``Vc0``, ``ia0``, ``wm0``
    when ``initial="free"`` (:func:`initial_state`).  ``starts``: the number of starts (:func:`start_values`;
    the further ones reuse the first one's final weights, so their costs compare) and their verdict
    (:func:`compare_starts`).  Keywords go to :func:`fit`.
    """
    from ..core.parameters import Parameters

    if formulation not in ("paper", "thevenin"):
        raise ValueError(f"formulation = {formulation!r}: must be 'paper' or 'thevenin'")
    if initial not in INITIAL:
        raise ValueError(f"initial = {initial!r}: must be one of {list(INITIAL)}")
    signals = tuple(s for s in SIGNALS if s in measured)
    unknown = [s for s in measured if s not in SIGNALS]
    if unknown or not signals:
        raise ValueError(f"measured signals {sorted(measured)}: need at least one of {list(SIGNALS)}"
                         + (f"; unknown {unknown}" if unknown else ""))
    params = tuple(default_parameters(signals) if params is None else params)
    bad = [n for n in params if n not in PARAMETERS]
    if bad:
        raise ValueError(f"unknown parameter(s) {bad}: estimable are {list(PARAMETERS)}")
    if not isinstance(p0, Parameters):
        raise TypeError("p0: a model.Parameters")
    if isinstance(starts, bool) or not isinstance(starts, (int, np.integer)) or starts < 1:
        raise ValueError(f"starts = {starts!r}: must be an integer >= 1")
    t = np.asarray(t, float)
    Voc = np.broadcast_to(np.asarray(Voc, float), t.shape)
    T_load = np.broadcast_to(np.asarray(T_load, float), t.shape)
    y = {s: np.asarray(measured[s], float) for s in signals}
    flat = {**p0.battery.to_mapping(), **p0.drivetrain.to_mapping()}
    names = list(params)
    x0 = [flat[n] for n in params]
    # the search box: SEARCH_DECADES decades either side of the start (a parameter driven further is not a fit;
    # it ends at a bound and is reported as such)
    lower = [v * 10.0 ** -SEARCH_DECADES for v in x0]
    upper = [v * 10.0 ** SEARCH_DECADES for v in x0]
    logs, rel = [True] * len(params), [MAX_REL_HALFWIDTH] * len(params)
    if "SOC" in signals:
        names.append(SOC0)
        x0.append(float(np.clip(y["SOC"][0], 1e-9, 1.0 - 1e-9)))
        lower.append(0.0), upper.append(1.0), logs.append(False), rel.append(None)
    if initial == "free":                        # start: the equilibrium at the first inputs under p0
        xeq = initial_state(p0, [Voc[0], T_load[0]], formulation)
        for key, state in FREE_STATES.items():
            names.append(key)
            x0.append(float(xeq[("Vc", "ia", "wm", "SOC").index(state)]))
            lower.append(-np.inf), upper.append(np.inf), logs.append(False), rel.append(None)
    names = tuple(names)
    kwargs.setdefault("max_rel_halfwidth", rel)

    base = _values(p0)

    def split(theta):
        # the model needs only the values (not a validated model.Parameters: they are positive by construction,
        # and the final estimate is validated by p0.replace below)
        v = dict(zip(names, np.asarray(theta, float)))
        p = dict(base, **{n: float(v[n]) for n in params})
        free = {k: v[k] for k in FREE_STATES} if initial == "free" else None
        return p, v.get(SOC0, p0.initial_state.SOC), free

    def model_signals(theta):
        p, soc0, free = split(theta)
        return predict(p, t, Voc, T_load, signals, formulation, soc0, free)

    m = sum(y[s].size for s in signals)

    def make_residuals(weights):
        def residuals(theta):
            try:
                yhat = model_signals(theta)
                r = np.concatenate([(y[s] - yhat[s]) / weights[s] for s in signals])
            except (ValueError, np.linalg.LinAlgError, FloatingPointError):
                r = None                          # e.g. no equilibrium at an extreme trial point
            if r is None or not np.all(np.isfinite(r)):
                return np.full(m, PENALTY)        # a trial step the solver rejects
            return r
        return residuals

    if sigma is not None:
        missing = [s for s in signals if s not in sigma]
        if missing:
            raise ValueError(f"sigma: no noise level for the measured signal(s) {missing}")
        w = {s: float(sigma[s]) for s in signals}
        f = fit(make_residuals(w), names, x0, lower, upper, level=level, sigma=1.0, log_scale=logs, **kwargs)
        source = "given"
    else:
        w = {s: noise_scale(y[s]) for s in signals}
        for s in signals:
            if not (np.isfinite(w[s]) and w[s] > 0):      # noise-free or quantised: 1e-6 of the signal's size
                w[s] = 1e-6 * max(float(np.ptp(y[s])), float(np.max(np.abs(y[s]))), 1e-12)
        # the first pass only sets the weights: the solver's Jacobian, no linearisation check
        first = dict(kwargs, check_linearity=False, jacobian="solver") if reweight else kwargs
        f = fit(make_residuals(w), names, x0, lower, upper, level=level, log_scale=logs, **first)
        if reweight:
            yhat = model_signals(f.estimate)
            w = {s: max(float(np.sqrt(np.mean((y[s] - yhat[s]) ** 2))), 1e-12 * max(1.0, float(np.ptp(y[s]))))
                 for s in signals}
            f = fit(make_residuals(w), names, f.estimate, lower, upper, level=level, log_scale=logs, **kwargs)
        source = "estimated"
    fits = [f]
    for j in range(1, int(starts)):        # the same residual function (final weights) from further starts
        xj = np.array(x0, float)
        xj[:len(params)] = start_values(x0[:len(params)], j)
        fits.append(fit(make_residuals(w), names, xj, lower, upper, level=level, log_scale=logs,
                        sigma=1.0 if sigma is not None else None, **kwargs))
    best, f = compare_starts(fits, level, sigma_known=sigma is not None)
    _, soc0, free = split(f.estimate)
    p_hat = p0.replace(**{n: float(v) for n, v in zip(names, f.estimate) if n in params}) if params else p0
    return PowertrainFit(fit=f, parameters=p_hat, sigma=w, sigma_source=source, predicted=model_signals(f.estimate),
                         soc0=float(soc0), free=free, formulation=formulation, initial=initial,
                         start_estimates=np.array([g.estimate for g in fits]),
                         start_costs=np.array([float(g.residuals @ g.residuals) for g in fits]), best_start=best)
