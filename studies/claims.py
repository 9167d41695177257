"""Claims audit: every qualitative claim of the paper's Sections 6.2-6.4 and 8.1, turned into a
computed test with a threshold and a verdict.

``compute(p, config)`` is pure: it evaluates the model at the parameters ``p`` with the study
settings ``config["studies"]`` and returns one row per (claim, formulation).  Nothing is
hard-coded: each verdict is the outcome of comparing a number measured on the model with a
threshold, so it flips when the parameters make the opposite true (``tests/test_claims.py``
shows the flips).  ``docs/claims.md`` gives, for each claim, the paper's words, the test, why the
test is a fair reading and what flips it.

Columns: ``id, section, claim, test, measured, threshold, verdict, formulation, evidence``.
``verdict`` is one of :data:`VERDICTS`; ``measured``/``threshold`` are floats (blank only for
"not testable"; never inf); ``formulation`` is ``paper``, ``thevenin`` or ``both`` (``both``: the
quantity is identical in the two formulations, e.g. poles, ``ia``, ``wm``, ``SOC``, ``Vterm`` at
constant ``Voc``).  Rows whose claim involves ``Voc`` as an input or the meaning of ``Vc`` come
twice; the capacitor-voltage rows are evaluated on the internal node voltage in both (``Vc`` for
the paper, ``Voc - Vc`` for Thevenin), so they compare like with like; 6.3-b adds a ``both`` row
comparing the two formulations' bandwidths.

Model functions behind the rows: :func:`model.modes` (poles, labels),
:func:`model.modes.drivetrain_damping_ratio` (the drivetrain pair's equivalent damping ratio),
:func:`model.bandwidth` / :func:`model.frequency.evaluate` (Bode), :func:`model.simulate` via
:func:`studies.common.step_simulation` (load steps), :func:`model.equilibrium` (post-step steady
states, horizon-independent), :func:`model.transient.step_metrics` (unified and drivetrain-only
steps), :func:`studies.regen.mirror_deviation` (regen vs motoring), :func:`model.energy.energies`.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

import scipy.optimize

import model
from model.frequency import evaluate, minimal_channel
from model.modes import ORIGIN_TOL, drivetrain_damping_ratio, pair_damping_ratio
from model.simulate import discretise, integrator_states
from model.statespace import terminal_voltage_row
from model.transient import step_metrics
from studies import common
from studies.regen import mirror_deviation

__all__ = ["COLUMNS", "VERDICTS", "compute", "main", "REPRODUCED", "PARTLY", "CONTRADICTED", "NOT_TESTABLE", "STUDY"]

# ============================================================================ STUDY DECLARATION (begin)
# The claims audit's entry in the study registry (studies/registry.py): its output, the config it
# reads (the whole config["studies"]), its caption and report category, and its section of report.md.
# Self-contained: it needs only studies.registry and studies.output.markdown.
from studies import registry as _registry  # noqa: E402


def report_section(t: dict, ctx: dict) -> list[str]:
    """Section 8 of report.md: the claims table."""
    from studies.output.markdown import md_table

    cl = t["claims"]
    return ["## 8. Claims audit", "",
            "Each qualitative claim of the paper, the quantitative test applied at these parameters and the verdict "
            "(full text: `tables/claims.csv`, method: `docs/claims.md`).", "",
            md_table(cl[[c for c in ("id", "formulation", "claim", "measured", "threshold", "verdict", "evidence")
                         if c in cl.columns]]), ""]


STUDY = _registry.Study(
    name="claims", order=80, category="8. Claims audit", reads=_registry.ALL, uses=("regen",),
    outputs={
        "table": _registry.table("tables/claims.csv", "claims", golden=True,
                                 columns=["id", "section", "claim", "test", "measured", "threshold", "verdict"],
                                 blanks={"measured": lambda df: df["verdict"] == "not testable",
                                         "threshold": lambda df: df["verdict"] == "not testable"}),
    },
    report=report_section,
)
# ============================================================================ STUDY DECLARATION (end)

COLUMNS = ["id", "section", "claim", "test", "measured", "threshold", "verdict", "formulation", "evidence"]
REPRODUCED, PARTLY, CONTRADICTED, NOT_TESTABLE = "reproduced", "partly", "contradicted", "not testable"
VERDICTS = (REPRODUCED, PARTLY, CONTRADICTED, NOT_TESTABLE)

# ---------------------------------------------------------------------------- thresholds
#: "immediate" Vc drop: share of its eventual change done when ia has done 90 % of its rise
IMMEDIATE_SHARE = 0.5
#: window reported in the evidence of the capacitor-voltage rows [s]
IMMEDIATE_WINDOW_S = 0.010
#: a current overshoot below this [%] is invisible on a scope ("lightly underdamped" needs more)
VISIBLE_OVERSHOOT_PCT = 1.0
#: "quasi-constant" SOC over the short horizon: |delta SOC| below this
SOC_QUASI_CONSTANT = 0.01
#: "slower decay": share of Vc's eventual change still to come when the current has risen
SLOW_SHARE = 0.5
#: the bandwidth "defines how quickly the system responds" if bandwidth x (63 % rise time of wm
#: after a Voc step) lies within [1/BANDWIDTH_FACTOR, BANDWIDTH_FACTOR] (1 for a first-order lag);
#: the two formulations' bandwidths "agree" within the same factor
BANDWIDTH_FACTOR = 2.0
#: the rise-time share (1 - 1/e) and the size of the Voc step (relative; the model is linear)
RISE_SHARE = 1.0 - math.exp(-1.0)
VOC_STEP_REL = 0.01
#: samples per decade of the geometric grid on which the rise is simulated before refinement
RISE_POINTS_PER_DECADE = 12
#: eigenstructure "fundamentally altered": drivetrain poles move by at least this fraction
ALTERED_SHIFT = 0.10
#: the battery's RC "interacts" with the drivetrain modes: they move by at least this fraction
INTERACTION_SHIFT = 0.05
WEAK_INTERACTION_SHIFT = 0.005
#: separated time scales: successive natural frequencies differ by at least this factor
SCALE_SEPARATION = 5.0
#: "significantly longer time constant": electrochemical / slowest drivetrain time constant
LONGER_TIME_CONSTANT = 10.0
#: a trend over a sweep counts if it moves by at least this (relative) amount...
TREND_REL = 0.01
#: ...and, for the current overshoot, by this many percentage points
OVERSHOOT_TREND_PP = 0.5
#: sag "amplified" by Rth: relative increase of the quasi-static sag over the Rth sweep
SAG_AMPLIFIED = 0.10
#: regen vs motoring trajectories "differ noticeably": mirror deviation relative to the excursion
MIRROR_ASYMMETRY = 0.01
#: energy asymmetry: "noticeable" (reproduced) and "present" (partly)
ENERGY_ASYMMETRY = 0.05
ENERGY_ASYMMETRY_MIN = 0.001
#: "optimistic margin"/"underestimated stress": relative difference that counts
MARGIN_REL = 0.01
STRESS_REL = 0.01
#: relative imaginary part below which a pole counts as real
REAL_TOL = 1e-9
#: tolerance of the monotonicity checks (relative to the range of the swept quantity)
MONO_TOL = 1e-9


# ---------------------------------------------------------------------------- helpers
def _row(id, section, claim, test, measured, threshold, verdict, formulation, evidence) -> dict[str, Any]:
    assert verdict in VERDICTS, verdict
    if verdict != NOT_TESTABLE:  # the table never holds inf, and blanks only for "not testable"
        assert measured is not None and np.isfinite(measured) and np.isfinite(threshold), (id, measured, threshold)
    else:
        assert measured is None and threshold is None, id
    return {"id": id, "section": section, "claim": claim, "test": test,
            "measured": float(measured) + 0.0 if measured is not None else math.nan,
            "threshold": float(threshold) if threshold is not None else math.nan,
            "verdict": verdict, "formulation": formulation, "evidence": evidence}


def _g(x: float) -> str:
    """Compact number for evidence sentences."""
    return f"{x + 0.0:.4g}"


def _poles_str(lam) -> str:
    out = []
    for l in lam:
        if abs(l.imag) > REAL_TOL * max(abs(l), 1.0):
            out.append(f"{l.real:.4g}{'+' if l.imag >= 0 else '-'}{abs(l.imag):.4g}j")
        else:
            out.append(f"{l.real:.4g}")
    return "[" + ", ".join(out) + "]"


class _Modes:
    """Modes table of a model with the selections the claims need (never by position)."""

    def __init__(self, sys):
        self.sys = sys
        self.df = model.modes(sys)
        df = self.df
        self.dynamic = df[df["natural_freq_rad_s"] > ORIGIN_TOL]
        self.n_origin = int((df["natural_freq_rad_s"] <= ORIGIN_TOL).sum())
        self.drivetrain = self.dynamic.loc[self._drivetrain_index()]
        if "participation_Vc" in self.dynamic:
            self.electrochemical = self.dynamic.loc[self.dynamic["participation_Vc"].idxmax()]
        else:
            self.electrochemical = None
        self.electromechanical = self.drivetrain.loc[self.drivetrain["participation_wm"].idxmax()]

    def _drivetrain_index(self) -> list:
        """The drivetrain modes: the two dynamic poles (a conjugate pair or two real poles, never
        half a pair) in which ``ia`` and ``wm`` take the largest total participation."""
        d = self.dynamic
        share = d.get("participation_ia", 0) + d.get("participation_wm", 0)
        real = [i for i in d.index if abs(d.at[i, "imag"]) <= REAL_TOL * d.at[i, "natural_freq_rad_s"]]
        upper = [i for i in d.index if d.at[i, "imag"] > REAL_TOL * d.at[i, "natural_freq_rad_s"]]
        options = [list(c) for c in itertools.combinations(real, 2)]
        for i in upper:  # a pair: the member with positive imaginary part and its conjugate
            conj = min((j for j in d.index if j != i),
                       key=lambda j: abs(complex(d.at[j, "real"], d.at[j, "imag"])
                                         - complex(d.at[i, "real"], -d.at[i, "imag"])))
            options.append([i, conj])
        if not options:
            return list(d.index)
        return max(options, key=lambda o: float(share[o].sum()))

    @staticmethod
    def poles(df) -> np.ndarray:
        return (df["real"] + 1j * df["imag"]).to_numpy()

    @property
    def drivetrain_poles(self) -> np.ndarray:
        return self.poles(self.drivetrain)

    @property
    def drivetrain_min_damping(self) -> float:
        return float(self.drivetrain["damping_ratio"].min())

    @property
    def drivetrain_zeta(self) -> float:
        """Equivalent damping ratio of the drivetrain pair, ``-(l1 + l2) / (2 sqrt(l1 l2))``: < 1 for a
        complex pair, > 1 for two real poles (growing as they split).  :func:`model.modes.drivetrain_damping_ratio`;
        where its labels do not single out two modes (the RC mode mixed into the pair) the same formula on
        the pair selected here by participation.  ``nan`` when ``l1 l2 <= 0`` (a pole at or right of 0)."""
        try:
            return drivetrain_damping_ratio(self.sys)
        except ValueError:
            return pair_damping_ratio(*self.drivetrain_poles)

    @property
    def drivetrain_min_decay(self) -> float:
        return float((-self.drivetrain["real"]).min())

    @property
    def complex_dynamic(self):
        d = self.dynamic
        return d[d["imag"].abs() > REAL_TOL * d["natural_freq_rad_s"]]


def _match(a: np.ndarray, b: np.ndarray) -> list[tuple[complex, complex]]:
    """Pairs (a_i, b_j) minimising the total distance (small sets: all permutations)."""
    best = min(itertools.permutations(range(len(b))), key=lambda perm: sum(abs(a[i] - b[j]) for i, j in enumerate(perm)))
    return [(a[i], b[j]) for i, j in enumerate(best)]


def _shift(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """(max relative |shift| |b - a|/|a|, total |shift|) between matched pole sets."""
    pairs = _match(a, b)
    return max(abs(y - x) / abs(x) for x, y in pairs), sum(abs(y - x) for x, y in pairs)


def _drivetrain_step(p: model.Parameters, s: dict[str, Any], include_Rs: bool = False) -> model.Simulation:
    """The configured load step on the two-state drivetrain fed by the ideal source ``Voc``.

    Kept here because :func:`studies.common.load_step` builds only the unified model; the grid,
    the inputs and the start follow it (``model.time_grid``, ``model.step_inputs``, the configured
    ``start``: the paper's initial ``ia``, ``wm``, or the equilibrium under the pre-step load)."""
    sys = model.drivetrain_only(p, include_Rs=include_Rs)
    Voc = p.battery.Voc
    t = model.time_grid(s["horizon_s"], s["dt_s"], [s["t_step_s"]])
    u = model.step_inputs(t, Voc, s["T_load_before_Nm"], s["T_load_step_Nm"], s["t_step_s"])
    if s["start"] == "paper":
        x0 = np.array([p.initial_state.ia, p.initial_state.wm])
    else:
        x0, _ = model.equilibrium(sys, np.array([Voc, s["T_load_before_Nm"]]))
    return model.simulate(sys, t, u, x0)


def _modal_split(sys, x0: np.ndarray, u: np.ndarray, row: np.ndarray, slow_pole: complex) -> tuple[float, float]:
    """(total, slow) change of the output ``row @ x`` from the state ``x0`` to the equilibrium under
    the constant input ``u``; ``slow`` is the part carried by the mode ``slow_pole`` (with its
    conjugate if complex).  Exact: ``x(t) - x_eq = sum_i v_i e^(lambda_i t) z_i`` on the states that
    are not pure integrators (SOC feeds nothing back and is not read by ``row``'s signals)."""
    A = np.asarray(sys.A, float)
    keep = [j for j in range(A.shape[0]) if j not in integrator_states(sys)]
    x_eq, _ = model.equilibrium(sys, u)
    lam, V = np.linalg.eig(A[np.ix_(keep, keep)])
    z = np.linalg.solve(V, (np.asarray(x0, float) - x_eq)[keep])
    r = (np.asarray(row, float)[keep] @ V) * z          # output contribution of each mode at t = 0
    i = int(np.argmin(np.abs(lam - slow_pole)))
    slow = {i}
    if abs(lam[i].imag) > REAL_TOL * abs(lam[i]):
        slow.add(int(np.argmin(np.abs(lam - np.conj(lam[i])))))
    return float(-r.sum().real), float(-r[sorted(slow)].sum().real)


def _rise_time(sys, p: model.Parameters, T_load: float, output: str = "wm") -> float:
    """63 % rise time [s] of ``output`` after a small ``Voc`` step (``VOC_STEP_REL``) from the
    equilibrium, ``T_load`` constant; ``nan`` if it never gets there (or the channel has no change).

    Simulated with :func:`model.simulate` (exact at the samples) on a grid from 1 % of the fastest to
    50 slowest time constants, ``RISE_POINTS_PER_DECADE`` evenly spaced samples per decade; the first
    crossing is refined on the exact solution."""
    Voc = p.battery.Voc
    u0, u1 = np.array([Voc, T_load]), np.array([Voc * (1 + VOC_STEP_REL), T_load])
    soc = {"SOC": p.initial_state.SOC}
    x0, _ = model.equilibrium(sys, u0, soc)
    x1, _ = model.equilibrium(sys, u1, soc)
    j = list(sys.state_labels).index(output)
    change = x1[j] - x0[j]
    lam = np.linalg.eigvals(np.asarray(sys.A, float))
    lam = lam[np.abs(lam) > ORIGIN_TOL]
    if change == 0 or not lam.size:
        return math.nan
    # decade by decade, uniform within each decade: one matrix exponential per decade in model.simulate
    k_lo = math.floor(math.log10(0.01 / np.abs(lam).max()))
    k_hi = math.ceil(math.log10(50.0 / np.abs(lam).min()))
    frac = 1.0 + 9.0 * np.arange(RISE_POINTS_PER_DECADE) / RISE_POINTS_PER_DECADE
    t = np.concatenate([[0.0], *(10.0 ** k * frac for k in range(k_lo, k_hi)), [10.0 ** k_hi]])
    sim = model.simulate(sys, t, np.tile(u1, (t.size, 1)), x0)
    done = (sim[output] - x0[j]) / change
    k = np.nonzero(done >= RISE_SHARE)[0]
    if not k.size:
        return math.nan
    A, B = np.asarray(sys.A, float), np.asarray(sys.B, float)

    def f(tt):
        Ad, Bd = discretise(A, B, tt)
        return ((Ad @ x0 + Bd @ u1)[j] - x0[j]) / change - RISE_SHARE

    return float(scipy.optimize.brentq(f, t[k[0] - 1], t[k[0]], xtol=1e-9 * t[k[0]], rtol=1e-9))


def _node(sim: model.Simulation, formulation: str) -> np.ndarray:
    """The battery's internal node voltage (the physically comparable "capacitor voltage"): ``Vc``
    in the paper's formulation, ``Voc - Vc`` in the Thevenin one (``Vc`` there is the RC-pair voltage)."""
    return sim["Vc"] if formulation == "paper" else sim["Voc"] - sim["Vc"]


def _node_eq(x: np.ndarray, formulation: str, Voc: float) -> float:
    return float(x[0] if formulation == "paper" else Voc - x[0])


NODE_TEXT = ("evaluated on the internal node voltage (Vc in the paper's formulation, Voc - Vc in the Thevenin "
             "one, where the state Vc is the RC-pair voltage)")


def _with(p: model.Parameters, name: str, value: float) -> model.Parameters:
    """``p`` with one battery value swept.  Only the swept value is checked (Rs >= 0, Rth and Cth > 0):
    the rest of ``p`` is taken as given, so a deliberately unvalidated parameter set (e.g. a negative
    friction in a test of the stability verdict) can still be swept."""
    if not np.isfinite(value) or value < 0 or (name != "Rs" and value == 0):
        raise ValueError(f"pole_migration sweep: {name} = {value!r} is not a valid value")
    return dataclasses.replace(p, battery=dataclasses.replace(p.battery, **{name: float(value)}))


def _monotone(y: np.ndarray, direction: int) -> bool:
    """Non-decreasing (+1) or non-increasing (-1) up to a tolerance relative to the range."""
    y = np.asarray(y, float)
    tol = MONO_TOL * max(np.max(np.abs(y)), 1e-300)
    return bool(np.all(direction * np.diff(y) >= -tol))


def _at(t: np.ndarray, y: np.ndarray, when: float) -> float:
    return float(np.interp(when, t, y))


# ---------------------------------------------------------------------------- context
class _Context:
    """Everything the claims share, computed once per ``compute`` call."""

    def __init__(self, p: model.Parameters, config: dict[str, Any]):
        self.p = p
        self.config = config
        st = config["studies"]
        self.s = common.step_settings(config, "step_load")
        self.r = common.step_settings(config, "regen")
        self.bode = st["bode"]
        self.sweeps = {k: sorted(float(v) for v in st["pole_migration"][k]) for k in ("Cth_F", "Rth_Ohm", "Rs_Ohm")}
        self.t_step = float(self.s["t_step_s"])
        self.sys = {f: model.unified(p, f) for f in model.FORMULATIONS}
        self.modes = _Modes(self.sys["paper"])
        self.modes_dt = _Modes(model.drivetrain_only(p))
        self.modes_dt_rs = _Modes(model.drivetrain_only(p, include_Rs=True))
        self._sims: dict = {}

    def step(self, formulation: str, which: str = "motoring") -> model.Simulation:
        """``motoring`` (step_load), ``regen`` or ``baseline`` (no step) on the unified model."""
        key = (formulation, which)
        if key not in self._sims:
            s = dict(self.r if which == "regen" else self.s)
            if which == "baseline":
                s["T_load_step_Nm"] = s["T_load_before_Nm"]
            self._sims[key] = common.step_simulation(self.p, formulation, s)
        return self._sims[key]

    def equilibrium(self, formulation: str, T_load: float, p: model.Parameters | None = None) -> np.ndarray:
        """Equilibrium state under ``(Voc, T_load)``, SOC held at the configured initial SOC."""
        p = p or self.p
        sys = self.sys[formulation] if p is self.p else model.unified(p, formulation)
        x, _ = model.equilibrium(sys, np.array([p.battery.Voc, T_load]), {"SOC": p.initial_state.SOC})
        return x

    def metrics(self, formulation: str = "paper", which: str = "motoring") -> dict[str, float]:
        return step_metrics(self.step(formulation, which), self.t_step)

    def sweep(self, name: str) -> list[dict[str, Any]]:
        """Per value of a pole-migration sweep: modes and the configured load step's metrics."""
        key = ("sweep", name)
        if key not in self._sims:
            sym = {"Cth_F": "Cth", "Rth_Ohm": "Rth", "Rs_Ohm": "Rs"}[name]
            out = []
            for v in self.sweeps[name]:
                pv = _with(self.p, sym, v)
                entry = {"value": v, "p": pv, "modes": _Modes(model.unified(pv, "paper"))}
                if name != "Cth_F":
                    entry["metrics"] = step_metrics(common.step_simulation(pv, "paper", self.s), self.t_step)
                out.append(entry)
            self._sims[key] = out
        return self._sims[key]


# ---------------------------------------------------------------------------- 6.2
def _claims_6_2(c: _Context) -> list[dict]:
    rows = []
    s, p = c.s, c.p
    m = c.metrics("paper")
    dT = s["T_load_step_Nm"] - s["T_load_before_Nm"]
    sim = c.step("paper")
    t = sim.t

    # 6.2-a: current rises to meet the torque demand
    d_ia = m["final_current_A"] - m["initial_current_A"]
    ratio = d_ia * p.drivetrain.Kt / dT if dT else 0.0
    ia = sim["ia"]
    k0 = int(np.nonzero(t >= c.t_step)[0][0])
    reach = np.nonzero(np.abs(ia[k0:] - m["initial_current_A"]) >= 0.9 * abs(d_ia))[0]
    t90 = float(t[k0 + reach[0]] - c.t_step) if reach.size and d_ia else math.nan
    ok = dT != 0 and ratio >= 0.9
    rows.append(_row(
        "6.2-a", "6.2", "The current exhibits a sharp transient increase to meet the torque demand.",
        "Kt * (ia_final - ia_before) / delta_T_load after the configured load step >= 0.9 (the current "
        "rises to carry the new load torque; 'sharp' is reported as the 90 % rise time, not judged)",
        ratio, 0.9, REPRODUCED if ok else CONTRADICTED, "both",
        f"ia rises from {_g(m['initial_current_A'])} A to {_g(m['final_current_A'])} A for a "
        f"{_g(dT)} N m step (Kt*delta_ia/delta_T = {_g(ratio)}); 90 % of the rise after {_g(t90)} s."))

    # 6.2-b: lightly underdamped current
    zeta = c.modes.drivetrain_min_damping
    ov = m["overshoot_pct"]
    if ov >= VISIBLE_OVERSHOOT_PCT and zeta < 1:
        v = REPRODUCED
    elif zeta < 1:
        v = PARTLY
    else:
        v = CONTRADICTED
    rows.append(_row(
        "6.2-b", "6.2", "The current is followed by a lightly underdamped response before settling.",
        f"current overshoot after the load step >= {VISIBLE_OVERSHOOT_PCT} % and min damping ratio of the "
        "drivetrain modes < 1 (reproduced); damping < 1 but overshoot invisible (partly); otherwise contradicted",
        ov, VISIBLE_OVERSHOOT_PCT, v, "both",
        f"overshoot {_g(ov)} %, {m['ia_oscillation_count']} oscillation(s) beyond the 2 % band; drivetrain "
        f"poles {_poles_str(c.modes.drivetrain_poles)} (min damping {_g(zeta)})."))

    # 6.2-c / 6.2-d: capacitor voltage, both formulations, compared like with like: on the internal
    # node voltage (Vc in the paper's formulation, Voc - Vc in the Thevenin one).  It is a capacitor
    # voltage: continuous, it cannot jump.  "Immediate" is judged against the current that causes it:
    # the share of its eventual change (to the equilibrium under the new load) done by the time ia has
    # completed 90 % of its rise.
    t_cur = c.t_step + t90 if np.isfinite(t90) else float(t[-1])
    for f in model.FORMULATIONS:
        simf = c.step(f)
        tf, vn, vt = simf.t, _node(simf, f), simf["Vterm"]
        vn0, vt0 = _at(tf, vn, c.t_step), _at(tf, vt, c.t_step)
        eventual = _node_eq(c.equilibrium(f, s["T_load_step_Nm"]), f, p.battery.Voc) - vn0
        done = (_at(tf, vn, t_cur) - vn0) / eventual if eventual else 0.0
        dvn10 = _at(tf, vn, c.t_step + IMMEDIATE_WINDOW_S) - vn0
        dvt10 = _at(tf, vt, c.t_step + IMMEDIATE_WINDOW_S) - vt0
        falls = eventual < 0
        state_note = ("" if f == "paper" else
                      f"; the state Vc (RC-pair voltage) itself moves the other way, by {_g(-eventual)} V eventually")
        if done >= IMMEDIATE_SHARE:
            v = REPRODUCED if falls else PARTLY
        else:
            v = CONTRADICTED
        rows.append(_row(
            "6.2-c", "6.2", "The battery capacitor voltage shows an immediate drop due to increased current draw.",
            f"{NODE_TEXT}: share of its eventual change (to the equilibrium under the new load) completed when ia "
            f"has completed 90 % of its rise >= {IMMEDIATE_SHARE} and it falls (reproduced); as fast but it rises "
            "(partly); otherwise contradicted (a capacitor voltage lags the current, it cannot jump)",
            done, IMMEDIATE_SHARE, v, f,
            f"when ia has done 90 % of its rise ({_g(t_cur - c.t_step)} s after the step) the node voltage has done "
            f"{_g(100 * done)} % of its eventual {_g(eventual)} V change; within {IMMEDIATE_WINDOW_S * 1e3:g} ms it "
            f"moves {_g(dvn10)} V while the terminal voltage moves {_g(dvt10)} V{state_note}."))

        # 6.2-d: followed by a slower decay governed by electrochemical dynamics
        tau_ec = float(c.modes.electrochemical["time_constant_s"])
        rest = 1.0 - done
        slower = tau_ec > 1.0 / c.modes.drivetrain_min_decay
        if rest >= SLOW_SHARE and slower:
            v = REPRODUCED if falls else PARTLY
        else:
            v = CONTRADICTED
        rows.append(_row(
            "6.2-d", "6.2", "... followed by a slower decay governed by electrochemical dynamics.",
            f"{NODE_TEXT}: share of its eventual change still to come when ia has completed 90 % of its rise >= "
            f"{SLOW_SHARE} and the electrochemical time constant exceeds the slowest drivetrain one, the node voltage "
            "decreasing (reproduced); the same with it increasing (partly); otherwise contradicted",
            rest, SLOW_SHARE, v, f,
            f"{_g(100 * rest)} % of the node voltage's {_g(eventual)} V change comes after the current has settled, "
            f"with the electrochemical time constant {_g(tau_ec)} s (slowest drivetrain "
            f"{_g(1.0 / c.modes.drivetrain_min_decay)} s){state_note}."))

    # 6.2-e: speed drops and settles to a new steady state: the post-step equilibrium, reached in two
    # stages (drivetrain modes, then the electrochemical mode), judged independently of the horizon
    wm = sim["wm"]
    x_pre = sim.x[k0]                                       # the state at the step (ia, wm, Vc continuous)
    x_eq = c.equilibrium("paper", s["T_load_step_Nm"])
    j_wm = model.STATES.index("wm")
    u_after = np.array([p.battery.Voc, s["T_load_step_Nm"]])
    slope = -dT / p.drivetrain.Jeq                          # change of dwm/dt at the step
    drop_eq = float(x_pre[j_wm] - x_eq[j_wm])
    row_wm = np.eye(len(model.STATES))[j_wm]
    total, slow = _modal_split(c.sys["paper"], x_pre, u_after, row_wm, complex(c.modes.electrochemical["real"],
                                                                              c.modes.electrochemical["imag"]))
    slow_share = slow / total if total else 0.0
    dyn_re = float(c.modes.dynamic["real"].max())
    converges = dyn_re < 0
    to_come = (float(wm[-1]) - x_eq[j_wm]) / drop_eq if drop_eq else 0.0
    if slope >= 0:
        v = CONTRADICTED
    elif converges and drop_eq > 0:
        v = REPRODUCED
    else:
        v = PARTLY
    tau_ec = float(c.modes.electrochemical["time_constant_s"])
    tau_dt = 1.0 / c.modes.drivetrain_min_decay
    if not converges:
        how = (f"it does not settle: a dynamic pole at {_g(dyn_re)} 1/s grows, so the post-step equilibrium "
               f"({_g(x_eq[j_wm])} rad/s, {_g(drop_eq)} rad/s below wm at the step) is never approached")
    else:
        stages = (f"in two stages: {_g(100 * (1 - slow_share))} % of the drop on the electromechanical time scale "
                  f"(drivetrain modes, slowest time constant {_g(tau_dt)} s), {_g(100 * slow_share)} % on the "
                  f"electrochemical one (tau {_g(tau_ec)} s)" if tau_ec >= SCALE_SEPARATION * tau_dt else
                  f"the electrochemical (tau {_g(tau_ec)} s) and drivetrain (slowest {_g(tau_dt)} s) time scales are "
                  f"not separated ({_g(100 * slow_share)} % of the drop in the electrochemical mode)")
        how = (f"settles {_g(drop_eq)} rad/s lower, at {_g(x_eq[j_wm])} rad/s (slowest dynamic pole {_g(dyn_re)} "
               f"1/s); {stages}")
    rows.append(_row(
        "6.2-e", "6.2", "The speed instantly drops upon load application and settles to a new steady-state value.",
        "the step makes dwm/dt fall at once (-delta_T/Jeq < 0), every dynamic pole decays (the response converges to "
        "the post-step equilibrium, model.equilibrium) and that equilibrium speed is lower: reproduced; drops but "
        "does not settle to a lower speed: partly; no drop: contradicted; measured: wm at the step minus the "
        "equilibrium speed [rad/s] (independent of the horizon)",
        drop_eq, 0.0, v, "both",
        f"wm starts falling at {_g(slope)} rad/s^2 and {how}; at the end of the {_g(s['horizon_s'])} s horizon wm = "
        f"{_g(float(wm[-1]))} rad/s, {_g(100 * to_come)} % of the drop still to come."))

    # 6.2-f: SOC quasi-constant over short horizons
    dsoc = abs(m["soc_change"])
    rows.append(_row(
        "6.2-f", "6.2", "The SOC evolves on a significantly slower time scale and appears quasi-constant over "
        "short simulation horizons.",
        f"|delta SOC| over the configured step horizon ({_g(s['horizon_s'])} s) < {SOC_QUASI_CONSTANT}, and the "
        "SOC mode is the integrator at the origin",
        dsoc, SOC_QUASI_CONSTANT,
        REPRODUCED if dsoc < SOC_QUASI_CONSTANT and c.modes.n_origin == 1 else CONTRADICTED, "both",
        f"SOC changes by {_g(m['soc_change'])} over {_g(s['horizon_s'])} s (Qnom = {_g(p.battery.Qnom)} C); "
        f"{c.modes.n_origin} pole(s) at the origin."))
    return rows


# ---------------------------------------------------------------------------- 6.3
def _claims_6_3(c: _Context) -> list[dict]:
    rows = []
    dyn = c.modes.dynamic
    max_re = float(dyn["real"].max()) if len(dyn) else math.nan
    n0 = c.modes.n_origin
    stable = max_re < 0 and n0 == 1
    soc_at_origin = n0 == 1 and c.modes.df.loc[c.modes.df["natural_freq_rad_s"] <= ORIGIN_TOL, "mode"].iloc[0] == "energy (SOC)"
    rows.append(_row(
        "6.3-a", "6.3", "All dynamic modes possess negative real parts; the remaining pole at the origin is the "
        "SOC integrator: stable with one marginally stable mode.",
        "max real part of the non-origin poles < 0 and exactly one pole at the origin, labelled energy (SOC)",
        max_re, 0.0, REPRODUCED if stable and soc_at_origin else CONTRADICTED, "both",
        f"poles {_poles_str(c.modes.poles(c.modes.df))}; {n0} at the origin "
        f"({'SOC' if soc_at_origin else 'not SOC'}); slowest dynamic decay {_g(-max_re)} 1/s."))

    # 6.3-b: the Voc -> wm bandwidth "defines how quickly the system can respond": per formulation,
    # against the speed at which wm actually follows a Voc step in that same model; then whether the two
    # formulations (one circuit at constant Voc) agree on it
    claim = ("Bode plots from Voc to wm determine the system bandwidth, which defines how quickly the system can "
             "respond to changes in control inputs.")
    b = c.bode
    omega = np.logspace(np.log10(b["omega_min_rad_s"]), np.log10(b["omega_max_rad_s"]), int(b["points"]))
    w_em = float(c.modes.electromechanical["natural_freq_rad_s"])
    tau_th = c.p.battery.Rth * c.p.battery.Cth
    T0 = c.s["T_load_before_Nm"]
    bws = {}
    for f in model.FORMULATIONS:
        sys = c.sys[f]
        if max_re >= 0:
            reason = f"the model is not stable (max real part {_g(max_re)} 1/s): no settled response to compare with"
        else:
            try:
                bw = model.bandwidth(sys, "Voc", "wm")
                reason = "" if np.isfinite(bw) else "|G(jw)| never falls 3 dB below |G(0)|"
            except ValueError as err:  # no DC gain or no -3 dB point: not measurable
                reason = str(err)
        if not reason:
            t63 = _rise_time(sys, c.p, T0)
            if not np.isfinite(t63):
                reason = "wm never reaches 63 % of its change after a Voc step"
        if reason:
            rows.append(_row("6.3-b", "6.3", claim, f"not testable: {reason}", None, None, NOT_TESTABLE, f,
                             reason + "."))
            continue
        bws[f] = bw
        g0 = abs(model.dc_gain(sys, "Voc", "wm"))
        mag = np.abs(evaluate(minimal_channel(sys, "Voc", "wm"), 1j * omega))
        peak_db = 20 * np.log10(mag.max() / g0)
        prod = bw * t63
        ok = 1 / BANDWIDTH_FACTOR <= prod <= BANDWIDTH_FACTOR
        rows.append(_row(
            "6.3-b", "6.3", claim,
            f"bandwidth x t63 within [1/{BANDWIDTH_FACTOR:g}, {BANDWIDTH_FACTOR:g}] (1 for a first-order lag), with the "
            f"Voc -> wm -3 dB bandwidth and t63 the 63 % rise time of wm after a {100 * VOC_STEP_REL:g} % Voc step from "
            "the equilibrium, simulated in the same model: the bandwidth is the speed at which wm follows Voc "
            "(reproduced); otherwise contradicted",
            prod, 1 / BANDWIDTH_FACTOR, REPRODUCED if ok else CONTRADICTED, f,
            f"bandwidth {_g(bw)} rad/s (1/bandwidth {_g(1 / bw)} s) vs t63 {_g(t63)} s (product {_g(prod)}); "
            f"electromechanical mode {_g(w_em)} rad/s, 1/(Rth Cth) = {_g(1 / tau_th)} rad/s; peak |G|/|G(0)| on "
            f"the Bode grid {_g(peak_db)} dB"
            + ("; Voc reaches the motor terminals directly." if f == "thevenin" else
               "; Voc enters only through dVc/dt, i.e. the Rth Cth low-pass, which sets both the bandwidth and the "
               "speed of wm's response here (see the 'both' row)." if abs(math.log(bw * tau_th)) <= math.log(BANDWIDTH_FACTOR)
               else "; Voc enters only through dVc/dt, the Rth Cth low-pass, which does not limit the response here.")))

    if len(bws) == 2:
        ratio = bws["paper"] / bws["thevenin"]
        agree = 1 / BANDWIDTH_FACTOR <= ratio <= BANDWIDTH_FACTOR
        rows.append(_row(
            "6.3-b", "6.3", claim,
            f"the Voc -> wm bandwidth is a property of the powertrain: the two formulations (the same circuit at "
            f"constant Voc: same poles, same load responses) give bandwidths within a factor {BANDWIDTH_FACTOR:g} "
            "(reproduced); they differ: partly (each is its own model's response speed, see the per-formulation rows, "
            "but the number depends on where the formulation injects Voc); measured: bandwidth paper / thevenin",
            ratio, 1 / BANDWIDTH_FACTOR, REPRODUCED if agree else PARTLY, "both",
            f"bandwidth {_g(bws['paper'])} rad/s in the paper's formulation (x Rth Cth = {_g(bws['paper'] * tau_th)}) vs "
            f"{_g(bws['thevenin'])} rad/s in the Thevenin one (/ electromechanical mode = {_g(bws['thevenin'] / w_em)}): "
            f"ratio {_g(ratio)}"
            + ("; the RC pair does not filter Voc below the drivetrain's own bandwidth, so the formulations agree."
               if agree else
               "; the paper's value is the battery's Rth Cth low-pass, an artefact of feeding Voc only through dVc/dt "
               "(the series Thevenin circuit applies Voc to the terminals): it does not describe how fast the "
               "drivetrain responds." if abs(math.log(bws["paper"] * tau_th)) <= math.log(BANDWIDTH_FACTOR) else
               "; where the formulation injects Voc (into the RC node through Rth, or in series with the RC pair) "
               "changes the channel, and so its bandwidth, though the poles are the same.")))
    else:
        rows.append(_row("6.3-b", "6.3", claim, "not testable: a formulation's bandwidth could not be measured",
                         None, None, NOT_TESTABLE, "both", "See the per-formulation rows."))
    return rows


# ---------------------------------------------------------------------------- 6.4.1
def _claims_6_4_1(c: _Context) -> list[dict]:
    rows = []
    dt, dtrs, uni = c.modes_dt.drivetrain_poles, c.modes_dt_rs.drivetrain_poles, c.modes.drivetrain_poles
    rel_total, abs_total = _shift(dt, uni)
    _, abs_rs = _shift(dt, dtrs)
    rel_rc, abs_rc = _shift(dtrs, uni)
    rs_share = abs_rs / (abs_rs + abs_rc) if abs_rs + abs_rc > 0 else math.nan
    n_complex_dt, n_complex_uni = len(c.modes_dt.complex_dynamic), len(c.modes.complex_dynamic)
    attribution = (f"of the total displacement {_g(abs_rs)} 1/s comes from Rs alone (drivetrain_only -> "
                   f"include_Rs) and {_g(abs_rc)} 1/s from the Rth||Cth dynamics (share of Rs "
                   f"{_g(100 * rs_share)} %)")
    rows.append(_row(
        "6.4.1-a", "6.4.1", "Coupling the Thevenin battery through the terminal voltage fundamentally alters the "
        "eigenstructure of the plant.",
        f"max relative displacement |lambda_unified - lambda_drivetrain_only| / |lambda_drivetrain_only| of the "
        f"matched drivetrain poles >= {ALTERED_SHIFT} (the order also rises from 2 to 4)",
        rel_total, ALTERED_SHIFT, REPRODUCED if rel_total >= ALTERED_SHIFT else CONTRADICTED, "both",
        f"drivetrain poles {_poles_str(dt)} ({n_complex_dt} complex) -> {_poles_str(uni)} ({n_complex_uni} complex), "
        f"max relative shift {_g(rel_total)}; {attribution}."))

    if rel_rc >= INTERACTION_SHIFT:
        v = REPRODUCED
    elif rel_rc >= WEAK_INTERACTION_SHIFT:
        v = PARTLY
    else:
        v = CONTRADICTED
    ec = c.modes.electrochemical
    rows.append(_row(
        "6.4.1-b", "6.4.1", "The electrochemical RC mode introduces a slow pole that interacts with the "
        "electromechanical modes (battery dynamics reshape the drivetrain's damping).",
        f"max relative displacement of the drivetrain poles caused by the Rth||Cth dynamics alone "
        f"(drivetrain_only(include_Rs=True) -> unified) >= {INTERACTION_SHIFT} (reproduced), >= "
        f"{WEAK_INTERACTION_SHIFT} (partly), else contradicted",
        rel_rc, INTERACTION_SHIFT, v, "both",
        f"slow pole {_g(float(ec['real']))} 1/s; drivetrain poles {_poles_str(dtrs)} with Rs only -> "
        f"{_poles_str(uni)} unified (relative shift {_g(rel_rc)}); {attribution}."))

    rows.append(_row(
        "6.4.1-c", "6.4.1", "Such eigenstructure-level interpretation is not explicitly provided in prior EV "
        "subsystem-focused modelling studies.",
        "not testable: a statement about the literature, not about the model", None, None, NOT_TESTABLE, "both",
        "No model quantity decides it."))
    return rows


# ---------------------------------------------------------------------------- 6.4.2
def _claims_6_4_2(c: _Context) -> list[dict]:
    rows = []
    dyn = c.modes.dynamic.sort_values("natural_freq_rad_s", ascending=False)
    wn = dyn["natural_freq_rad_s"].to_numpy()
    ratios = wn[:-1] / wn[1:] if wn.size > 1 else np.array([])
    min_ratio = float(ratios.min()) if ratios.size else 0.0
    labels = list(c.modes.df.sort_values("natural_freq_rad_s", ascending=False)["mode"])
    expected = ["electrical", "electromechanical", "electrochemical", "energy (SOC)"]
    labels_ok = labels == expected
    sep = min_ratio >= SCALE_SEPARATION and c.modes.n_origin == 1
    if sep and labels_ok:
        v = REPRODUCED
    elif sep or labels_ok:
        v = PARTLY
    else:
        v = CONTRADICTED
    rows.append(_row(
        "6.4.2-a", "6.4.2", "Four distinct, separated time scales: fast electrical, intermediate "
        "electromechanical, slow electrochemical, very slow energy (SOC integrator).",
        f"min ratio of successive natural frequencies of the dynamic modes >= {SCALE_SEPARATION:g}, one pole at the "
        f"origin, and participation-factor labels fast->slow = {expected} (both: reproduced; one: partly)",
        min_ratio, SCALE_SEPARATION, v, "both",
        f"natural frequencies {', '.join(_g(x) for x in wn)} rad/s + origin (successive ratios "
        f"{', '.join(_g(x) for x in ratios)}); labels {labels}."))

    tau_ec = float(c.modes.electrochemical["time_constant_s"])
    tau_dt = 1.0 / c.modes.drivetrain_min_decay
    r = tau_ec / tau_dt
    rows.append(_row(
        "6.4.2-b", "6.4.2", "Following a step load disturbance, motor current responds almost instantaneously, "
        "while the capacitor voltage evolves over a significantly longer time constant.",
        f"time constant of the electrochemical (Vc) mode / slowest drivetrain time constant >= "
        f"{LONGER_TIME_CONSTANT:g}",
        r, LONGER_TIME_CONSTANT, REPRODUCED if r >= LONGER_TIME_CONSTANT else CONTRADICTED, "both",
        f"electrochemical time constant {_g(tau_ec)} s vs slowest drivetrain time constant {_g(tau_dt)} s "
        f"(ratio {_g(r)})."))

    m = c.metrics("paper")
    osc = m["ia_oscillation_count"]
    osc_rs = step_metrics(_drivetrain_step(c.p, c.s, include_Rs=True), c.t_step)["ia_oscillation_count"]
    if osc >= 1 and osc > osc_rs:
        v = REPRODUCED
    elif osc >= 1:
        v = PARTLY
    else:
        v = CONTRADICTED
    rows.append(_row(
        "6.4.2-c", "6.4.2", "This delayed voltage response introduces a temporary energy imbalance that "
        "manifests as underdamped current oscillations.",
        "sign changes of ia - ia_final beyond the 2 % band after the load step >= 1 and more than in the same "
        "drivetrain with Rs but no RC pair (reproduced: oscillations caused by the RC delay); oscillations also "
        "without the RC pair (partly); none (contradicted)",
        float(osc), 1.0, v, "both",
        f"{osc} oscillation(s) in the unified model, {osc_rs} in the drivetrain with Rs only; overshoot "
        f"{_g(m['overshoot_pct'])} %; unified dynamic poles {_poles_str(c.modes.poles(c.modes.dynamic))}."))
    return rows


# ---------------------------------------------------------------------------- 6.4.3
def _trend(values: np.ndarray, direction: int, rel: bool = True, minimum: float = TREND_REL) -> tuple[bool, float]:
    """(monotone in ``direction`` and moved by at least ``minimum``, signed change first -> last
    in ``direction``, relative to the first value if ``rel``)."""
    y = np.asarray(values, float)
    change = direction * (y[-1] - y[0])
    if rel:
        change = change / abs(y[0]) if y[0] else change  # from zero: the absolute change
    return _monotone(y, direction) and change >= minimum, float(change)


def _claims_6_4_3(c: _Context) -> list[dict]:
    rows = []
    # (i) Cth -> electrochemical pole toward the imaginary axis
    sw = c.sweep("Cth_F")
    re = np.array([float(e["modes"].electrochemical["real"]) for e in sw])
    steps = np.diff(re)
    frac = float(np.mean(steps > 0)) if steps.size else 0.0
    ok = steps.size > 0 and frac == 1.0
    rows.append(_row(
        "6.4.3-a", "6.4.3", "Increasing the battery capacitance Cth shifts the electrochemical pole closer to the "
        "imaginary axis, increasing the dominance of slow dynamics.",
        "fraction of steps of the configured Cth sweep (ascending) in which the real part of the electrochemical "
        "(largest Vc participation) pole moves toward 0; monotone (= 1) required",
        frac, 1.0, REPRODUCED if ok else (PARTLY if frac >= 0.5 else CONTRADICTED), "both",
        f"Cth {', '.join(_g(x) for x in c.sweeps['Cth_F'])} F -> electrochemical pole "
        f"{', '.join(_g(x) for x in re)} 1/s."))

    # (ii) Rth -> voltage sag and electrical damping.  The sag is measured without the horizon: the
    # quasi-static sag Vterm(equilibrium before) - Vterm(equilibrium after), split exactly into the part
    # done by the drivetrain modes (the transient sag) and the part carried by the electrochemical mode
    sw = c.sweep("Rth_Ohm")
    rth = c.sweeps["Rth_Ohm"]
    T0, T1 = c.s["T_load_before_Nm"], c.s["T_load_step_Nm"]
    sag_qs, sag_fast = [], []
    for e in sw:
        pv, mv = e["p"], e["modes"]
        cv, dv = terminal_voltage_row(pv, "paper")
        u0, u1 = np.array([pv.battery.Voc, T0]), np.array([pv.battery.Voc, T1])
        x0, x1 = c.equilibrium("paper", T0, pv), c.equilibrium("paper", T1, pv)
        total, slow = _modal_split(mv.sys, x0, u1, cv, complex(mv.electrochemical["real"], mv.electrochemical["imag"]))
        sag_qs.append(float((cv @ x0 + dv @ u0) - (cv @ x1 + dv @ u1)))
        sag_fast.append(-(total - slow))
    sag_qs, sag_fast = np.array(sag_qs), np.array(sag_fast)
    sag_ok, sag_ch = _trend(sag_qs, +1, minimum=SAG_AMPLIFIED)
    _, fast_ch = _trend(sag_fast, +1, minimum=SAG_AMPLIFIED)

    zeta = {k: np.array([e["modes"].drivetrain_zeta for e in c.sweep(k)]) for k in ("Rth_Ohm", "Rs_Ohm")}
    z_ok, z_ch = {}, {}
    for k in zeta:
        z_ok[k], z_ch[k] = _trend(zeta[k], -1) if np.all(np.isfinite(zeta[k])) else (False, math.nan)

    def _zeta_text(k):
        vals = c.sweeps[k]
        ch = z_ch[k]
        word = ("undefined" if not np.isfinite(ch) else "flat" if abs(ch) < TREND_REL else
                "falls" if ch > 0 else "rises")
        return (f"{k.split('_')[0]} {_g(vals[0])} -> {_g(vals[-1])} Ohm: drivetrain-pair damping ratio "
                f"{', '.join(_g(x) for x in zeta[k])}, {word} (relative decrease {_g(ch)})")

    no_zeta = {k: f"not testable: the drivetrain pair has no damping ratio (l1 l2 <= 0, a pole at or right of the "
                  f"origin) somewhere on the {k.split('_')[0]} sweep" for k in zeta if not np.isfinite(z_ch[k])}
    zeta_rule = (f"the equivalent damping ratio of the drivetrain pair, -(l1 + l2)/(2 sqrt(l1 l2)) "
                 f"(model.modes.drivetrain_damping_ratio: < 1 complex pair, > 1 two real poles), decreases "
                 f"monotonically by >= {100 * TREND_REL:g} % (relative)")
    n = int(sag_ok) + int(z_ok["Rth_Ohm"])
    rows.append(_row(
        "6.4.3-b", "6.4.3", "Higher internal resistance Rth amplifies voltage sag, indirectly reducing electrical "
        "damping in the drivetrain.",
        f"two parts over the Rth sweep: (1) the quasi-static terminal-voltage sag of the load step, Vterm at the "
        f"equilibrium before minus after (independent of the horizon), increases monotonically by >= "
        f"{100 * SAG_AMPLIFIED:g} %; (2) {zeta_rule} (6.4.3-c); both: reproduced, one: partly, neither: "
        "contradicted; measured: the relative increase of the quasi-static sag",
        sag_ch, SAG_AMPLIFIED, {2: REPRODUCED, 1: PARTLY, 0: CONTRADICTED}[n], "both",
        f"Rth {_g(rth[0])} -> {_g(rth[-1])} Ohm: quasi-static sag {', '.join(_g(x) for x in sag_qs)} V (relative "
        f"change {_g(sag_ch)}); of it, the transient part done by the drivetrain modes is "
        f"{', '.join(_g(x) for x in sag_fast)} V (relative change {_g(fast_ch)}), the rest builds up with the "
        f"electrochemical mode (tau ~ Rth Cth = {_g(rth[0] * c.p.battery.Cth)}-{_g(rth[-1] * c.p.battery.Cth)} s); "
        "damping part: " + _zeta_text("Rth_Ohm") + "."))

    if "Rth_Ohm" in no_zeta:
        rows.append(_row("6.4.3-c", "6.4.3", "Higher Rth (amplifying voltage sag) indirectly reduces electrical damping "
                         "in the drivetrain.", no_zeta["Rth_Ohm"], None, None, NOT_TESTABLE, "both",
                         _zeta_text("Rth_Ohm") + "."))
    else:
        rows.append(_row(
            "6.4.3-c", "6.4.3", "Higher Rth (amplifying voltage sag) indirectly reduces electrical damping in the "
            "drivetrain.",
            f"over the Rth sweep, {zeta_rule} (reproduced); otherwise contradicted; measured: the relative decrease",
            z_ch["Rth_Ohm"], TREND_REL, REPRODUCED if z_ok["Rth_Ohm"] else CONTRADICTED, "both",
            _zeta_text("Rth_Ohm") + f"; the per-pole damping ratio is 1 for every real pole and cannot show a change "
            f"once the pair is real."))

    if no_zeta:
        rows.append(_row("6.4.3-d", "6.4.3", "The electromechanical pole pair becomes less damped as battery impedance "
                         "increases.", next(iter(no_zeta.values())), None, None, NOT_TESTABLE, "both",
                         _zeta_text("Rs_Ohm") + "; " + _zeta_text("Rth_Ohm") + "."))
    else:
        n_ok = sum(z_ok.values())
        rows.append(_row(
            "6.4.3-d", "6.4.3", "The electromechanical pole pair becomes less damped as battery impedance increases.",
            f"over both the Rs and the Rth sweeps, {zeta_rule}: both (reproduced), one (partly), neither "
            "(contradicted); measured: the smaller of the two relative decreases",
            min(z_ch.values()), TREND_REL, {2: REPRODUCED, 1: PARTLY, 0: CONTRADICTED}[n_ok], "both",
            _zeta_text("Rs_Ohm") + "; " + _zeta_text("Rth_Ohm")
            + "."))

    over = {k: np.array([e["metrics"]["overshoot_pct"] for e in c.sweep(k)]) for k in ("Rth_Ohm", "Rs_Ohm")}
    o_ok, o_ch = {}, {}
    for k in over:
        o_ok[k], o_ch[k] = _trend(over[k], +1, rel=False, minimum=OVERSHOOT_TREND_PP)
    n_ok = sum(o_ok.values())
    rows.append(_row(
        "6.4.3-e", "6.4.3", "... leading to increased current overshoot under load disturbances.",
        f"current overshoot after the load step increases monotonically by >= {OVERSHOOT_TREND_PP:g} percentage "
        "points over both the Rs and the Rth sweeps (reproduced), over one (partly), over neither (contradicted); "
        "measured: the smaller of the two increases [pp]",
        min(o_ch.values()), OVERSHOOT_TREND_PP, {2: REPRODUCED, 1: PARTLY, 0: CONTRADICTED}[n_ok], "both",
        "; ".join(f"{k.split('_')[0]} sweep: overshoot {', '.join(_g(x) for x in over[k])} %" for k in over) + "."))
    return rows


# ---------------------------------------------------------------------------- 6.4.4
def _claims_6_4_4(c: _Context) -> list[dict]:
    rows = []
    dm = c.s["T_load_step_Nm"] - c.s["T_load_before_Nm"]
    dr = c.r["T_load_step_Nm"] - c.r["T_load_before_Nm"]
    k = dr / dm if dm else math.nan

    # (a) regen: the capacitor voltage rises, the current reverses; per formulation, compared like with
    # like on the internal node voltage (Vc for the paper, Voc - Vc for Thevenin)
    for f in model.FORMULATIONS:
        sim = c.step(f, "regen")
        mr = c.metrics(f, "regen")
        k0 = int(np.nonzero(sim.t >= c.t_step)[0][0])
        vn = _node(sim, f)
        dvn = float(vn[-1] - vn[k0])
        reversed_ = mr["final_current_A"] < 0  # the current flows into the battery: it charges
        n = int(reversed_) + int(dvn > 0)
        rows.append(_row(
            "6.4.4-a", "6.4.4", "During regenerative operation the motor injects energy back into the battery, "
            "resulting in a rise in capacitor voltage and reversal of current direction.",
            f"{NODE_TEXT}: under the configured regen step, its change node(end) - node(before) > 0 and ia(end) < 0, "
            "i.e. the battery charges (both: reproduced; one: partly; none: contradicted); measured: the change of "
            "the node voltage [V]",
            dvn, 0.0, {2: REPRODUCED, 1: PARTLY, 0: CONTRADICTED}[n], f,
            f"T_load {_g(c.r['T_load_before_Nm'])} -> {_g(c.r['T_load_step_Nm'])} N m: ia {_g(mr['initial_current_A'])} "
            f"-> {_g(mr['final_current_A'])} A, the node voltage changes by {_g(dvn)} V"
            + ("" if f == "paper" else f" (the state Vc, the RC-pair voltage, by {_g(mr['vc_change_V'])} V)")
            + "."))

    if not (dm and dr):
        for cid in ("6.4.4-b", "6.4.4-c"):
            rows.append(_row(cid, "6.4.4", "Regen vs motoring asymmetry (trajectories / energy).",
                             "not testable: the configured motoring or regen step has zero size", None, None,
                             NOT_TESTABLE, "both", f"delta_T motoring {_g(dm)} N m, regen {_g(dr)} N m."))
        return rows

    # (b) trajectories: the regen study's mirror deviation (studies.regen.mirror_deviation, about the
    # unstepped baseline) of the regen response from the motoring one, the motoring excursion scaled to
    # the regen step size (k = delta_T_regen / delta_T_motoring; k = -1 in the configured study)
    worst, where = 0.0, ""
    for f in model.FORMULATIONS:
        base, mot, reg = c.step(f, "baseline"), c.step(f, "motoring"), c.step(f, "regen")
        if k != -1:  # the motoring excursion rescaled: base + (-k) (mot - base)
            mot = dataclasses.replace(mot, x=base.x - k * (mot.x - base.x), y=base.y - k * (mot.y - base.y),
                                      u=base.u - k * (mot.u - base.u))
        dev = mirror_deviation(mot, reg, c.t_step, baseline=base)
        if dev >= worst:
            worst, where = dev, f
    rows.append(_row(
        "6.4.4-b", "6.4.4", "The transient response during regenerative braking differs noticeably from motoring "
        "operation, particularly in the voltage and current trajectories.",
        f"studies.regen.mirror_deviation of the regen response from the motoring one (max over ia and wm of "
        f"|d_regen - k d_motoring| / max|k d_motoring|, d = response minus the unstepped baseline, k = delta_T_regen / "
        f"delta_T_motoring), max over both formulations; >= {MIRROR_ASYMMETRY} means the trajectories differ "
        "(reproduced), below: they are scaled mirror images (contradicted)",
        worst, MIRROR_ASYMMETRY, REPRODUCED if worst >= MIRROR_ASYMMETRY else CONTRADICTED, "both",
        f"largest mirror deviation {_g(worst)} of the excursion ({where} formulation, k = {_g(k)}); a linear model "
        "obeys superposition, so the regen excursion is k times the motoring one up to rounding, and so are the "
        "voltages (Vc, Vterm: linear in the state, driven by ia)."))

    # (c) energy flow: battery terminal energy drawn in motoring vs recovered in regen.  The
    # terminal power Vterm*ia is the same in both formulations at constant Voc (paper used).
    e = {}
    for which in ("baseline", "motoring", "regen"):
        en = model.energy.energies(c.step("paper", which), c.p, "paper").iloc[-1]
        e[which] = (float(en["E_battery_J"]), float(en["E_source_J"]))

    def _asym(i):
        a, b = e["motoring"][i] - e["baseline"][i], e["regen"][i] - e["baseline"][i]
        return a, b, (abs(a - b / k) / max(abs(a), abs(b / k)) if a or b else 0.0)

    dE_m, dE_r, asym = _asym(0)
    _, _, asym_src = _asym(1)
    if asym >= ENERGY_ASYMMETRY:
        v = REPRODUCED
    elif asym >= ENERGY_ASYMMETRY_MIN:
        v = PARTLY
    else:
        v = CONTRADICTED
    rows.append(_row(
        "6.4.4-c", "6.4.4", "Simulations under negative load torque reveal asymmetric energy flow behaviour, "
        "arising from the interaction between electrochemical storage and electromechanical energy conversion.",
        "battery-terminal energy over the horizon, minus the unstepped baseline: asymmetry |dE_motoring - "
        f"dE_regen/k| / max(|dE_motoring|, |dE_regen/k|) >= {ENERGY_ASYMMETRY} (reproduced), >= "
        f"{ENERGY_ASYMMETRY_MIN} (partly: present, only through the quadratic losses), else contradicted",
        asym, ENERGY_ASYMMETRY, v, "both",
        f"extra battery energy {_g(dE_m)} J drawn in motoring vs {_g(dE_r)} J in regen (asymmetry {_g(asym)}); "
        "the linear parts cancel exactly; the rest is the even term delta_Vterm * delta_ia (the sag lowers the "
        "power drawn in motoring, the voltage rise raises the power returned in regen); the energy taken from the "
        f"ideal source Voc is linear in the state and mirrors exactly (asymmetry {_g(asym_src)})."))
    return rows


# ---------------------------------------------------------------------------- 6.4.5
def _claims_6_4_5(c: _Context) -> list[dict]:
    rows = []
    dec_dt, dec_uni = c.modes_dt.drivetrain_min_decay, c.modes.drivetrain_min_decay
    z_dt, z_uni = c.modes_dt.drivetrain_zeta, c.modes.drivetrain_zeta
    claim = "Ignoring electrochemical (battery) dynamics can lead to overly optimistic stability margins."
    if dec_uni <= 0 or not (np.isfinite(z_dt) and np.isfinite(z_uni)):
        rows.append(_row("6.4.5-a", "6.4.5", claim, "not testable: a model has a drivetrain pole at or right of the "
                         "origin, so no margin or damping ratio to compare", None, None, NOT_TESTABLE, "both",
                         f"slowest drivetrain decay {_g(dec_dt)} vs {_g(dec_uni)} 1/s; pair damping {_g(z_dt)} vs "
                         f"{_g(z_uni)}."))
    else:
        ratio = dec_dt / dec_uni
        opt_decay = ratio >= 1 + MARGIN_REL
        opt_zeta = z_dt >= z_uni + MARGIN_REL * z_uni
        n = int(opt_decay) + int(opt_zeta)
        rows.append(_row(
            "6.4.5-a", "6.4.5", claim,
            f"drivetrain_only vs unified drivetrain modes: slowest decay rate ratio dt/unified >= {1 + MARGIN_REL:g} "
            f"and drivetrain-pair damping ratio (model.modes.drivetrain_damping_ratio) dt >= unified x "
            f"{1 + MARGIN_REL:g} (both optimistic: reproduced; one: partly; neither: contradicted); measured: the "
            "decay-rate ratio",
            ratio, 1 + MARGIN_REL, {2: REPRODUCED, 1: PARTLY, 0: CONTRADICTED}[n], "both",
            f"slowest drivetrain decay {_g(dec_dt)} 1/s (drivetrain only) vs {_g(dec_uni)} 1/s (unified); pair "
            f"damping {_g(z_dt)} vs {_g(z_uni)}; the unified model also has the slow RC pole "
            f"{_g(float(c.modes.electrochemical['real']))} 1/s."))

    m_uni = c.metrics("paper")
    m_dt = step_metrics(_drivetrain_step(c.p, c.s), c.t_step)
    ex_uni = abs(m_uni["peak_current_A"] - m_uni["final_current_A"])
    ex_dt = abs(m_dt["peak_current_A"] - m_dt["final_current_A"])
    claim = ("Ignoring battery dynamics leads to inaccurate prediction of (underestimates) current stress during "
             "sudden torque demands.")
    if m_dt["peak_current_A"] == 0:
        rows.append(_row("6.4.5-b", "6.4.5", claim, "not testable: the drivetrain-only peak current is 0 (no step)",
                         None, None, NOT_TESTABLE, "both", f"peak ia {_g(m_uni['peak_current_A'])} A unified vs 0 A."))
    else:
        ratio = abs(m_uni["peak_current_A"]) / abs(m_dt["peak_current_A"])
        higher_peak = ratio >= 1 + STRESS_REL
        higher_excess = ex_uni > ex_dt * (1 + STRESS_REL) + 1e-9 * max(abs(m_uni["final_current_A"]), 1.0)
        n = int(higher_peak) + int(higher_excess)
        rows.append(_row(
            "6.4.5-b", "6.4.5", claim,
            f"after the configured load step, each model from its own start (model.transient.step_metrics on both): "
            f"|peak ia| unified / drivetrain_only >= {1 + STRESS_REL:g} and the transient excess |peak - final| is "
            "larger in the unified model (both: reproduced; one: partly; neither: contradicted); measured: the peak "
            "ratio",
            ratio, 1 + STRESS_REL, {2: REPRODUCED, 1: PARTLY, 0: CONTRADICTED}[n], "both",
            f"peak ia {_g(m_uni['peak_current_A'])} A unified vs {_g(m_dt['peak_current_A'])} A drivetrain only (ratio "
            f"{_g(ratio)}); excess over the final value {_g(ex_uni)} vs {_g(ex_dt)} A (overshoot "
            f"{_g(m_uni['overshoot_pct'])} % vs {_g(m_dt['overshoot_pct'])} %)."))

    rows.append(_row(
        "6.4.5-c", "6.4.5", "The unified framework provides a critical foundation for co-design of motor "
        "controllers and battery management systems.",
        "not testable: a statement about usefulness for future design work, with no model quantity attached",
        None, None, NOT_TESTABLE, "both", "No model quantity decides it."))
    return rows


# ---------------------------------------------------------------------------- 8.1
def _claims_8_1(c: _Context) -> list[dict]:
    cx = c.modes.complex_dynamic
    zeta = float(c.modes.dynamic["damping_ratio"].min())
    osc = c.metrics("paper")["ia_oscillation_count"]
    if len(cx) and zeta < 1 and osc >= 1:
        v = REPRODUCED
    elif len(cx) and zeta < 1:
        v = PARTLY
    else:
        v = CONTRADICTED
    return [_row(
        "8.1-a", "8.1", "The time response showed a minor underdamped oscillation consistent with the complex "
        "conjugate pair of system poles.",
        "the unified model has a complex pair (min damping ratio of the dynamic poles < 1) and ia oscillates "
        "after the load step (reproduced); pair without a visible oscillation (partly); no complex pair "
        "(contradicted); measured: min damping ratio",
        zeta, 1.0, v, "both",
        f"unified dynamic poles {_poles_str(c.modes.poles(c.modes.dynamic))}: {len(cx)} complex; {osc} current "
        f"oscillation(s); the only complex pair in the paper's Fig. 12 is the drivetrain-only one "
        f"{_poles_str(c.modes_dt.drivetrain_poles)}.")]


# ---------------------------------------------------------------------------- entry points
def compute(p: model.Parameters, config: dict[str, Any]) -> pd.DataFrame:
    """The claims table at parameters ``p`` with the study settings of ``config`` (pure)."""
    c = _Context(p, config)
    rows = []
    for part in (_claims_6_2, _claims_6_3, _claims_6_4_1, _claims_6_4_2, _claims_6_4_3, _claims_6_4_4,
                 _claims_6_4_5, _claims_8_1):
        rows += part(c)
    df = pd.DataFrame(rows, columns=COLUMNS)
    df["measured"] = df["measured"].astype(float)
    df["threshold"] = df["threshold"].astype(float)
    return df


def main(config: dict[str, Any], outputs, config_text: str | None = None) -> None:
    """Compute the claims table at the configured parameters and write it to ``outputs["table"]``
    (``outputs`` may also be the path itself, the former ``main(config, out_csv)``)."""
    from studies.output import write_csv

    out_csv = outputs["table"] if isinstance(outputs, Mapping) else outputs
    write_csv(compute(common.parameters(config), config), out_csv)


if __name__ == "__main__":  # pragma: no cover - Snakemake calls main()
    import sys

    main(common.load_config(sys.argv[1]), sys.argv[2])
