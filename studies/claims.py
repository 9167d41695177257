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
"not testable"); ``formulation`` is ``paper``, ``thevenin`` or ``both`` (``both``: the quantity is
identical in the two formulations, e.g. poles, ``ia``, ``wm``, ``SOC``, ``Vterm`` at constant
``Voc``).  Rows whose claim involves ``Voc`` as an input or the meaning of ``Vc`` come twice.

Model functions behind the rows: :func:`model.modes` (poles, damping, labels),
:func:`model.bandwidth` / :func:`model.frequency.evaluate` (Bode), :func:`model.simulate` via
:func:`studies.common.step_simulation` (load steps), :func:`model.transient.step_metrics`,
:func:`model.energy.energies`.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from typing import Any

import numpy as np
import pandas as pd

import model
from model.frequency import evaluate, minimal_channel
from model.modes import ORIGIN_TOL
from model.transient import SETTLING_BAND, step_metrics
from studies import common

__all__ = ["COLUMNS", "VERDICTS", "compute", "main", "REPRODUCED", "PARTLY", "CONTRADICTED", "NOT_TESTABLE"]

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
#: "settled": speed change over the last SETTLE_TAIL_S of the horizon, relative to the drop
SETTLE_TAIL_S = 0.5
SETTLED_FRACTION = 0.02
#: "quasi-constant" SOC over the short horizon: |delta SOC| below this
SOC_QUASI_CONSTANT = 0.01
#: "slower decay": share of Vc's eventual change still to come when the current has risen
SLOW_SHARE = 0.5
#: a bandwidth "reflects the drivetrain" if within this factor of the electromechanical mode
BANDWIDTH_FACTOR = 2.0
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
#: sag "amplified" by Rth: relative increase of the transient sag over the Rth sweep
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


def _ia_metrics(t: np.ndarray, ia: np.ndarray, t_step: float) -> dict[str, float]:
    """Peak, overshoot and oscillation count of ``ia`` after a step, with the definitions of
    :func:`model.transient.step_metrics` (which needs the unified model's Vc and SOC)."""
    k0 = int(np.nonzero(t >= t_step)[0][0])
    i0, i_final = float(ia[k0]), float(ia[-1])
    change = i_final - i0
    seg = ia[k0:]
    peak = float(seg.max() if change >= 0 else seg.min())
    overshoot = 100.0 * max(0.0, (peak - i_final) / change) if change != 0 else 0.0
    band = SETTLING_BAND * abs(change)
    dev = seg - i_final
    big = dev[np.abs(dev) > band]
    osc = int(np.sum(np.diff(np.sign(big)) != 0)) if big.size > 1 else 0
    return {"initial_current_A": i0, "peak_current_A": peak, "final_current_A": i_final,
            "overshoot_pct": overshoot, "ia_oscillation_count": osc}


def _drivetrain_step(p: model.Parameters, s: dict[str, Any], include_Rs: bool = False) -> model.Simulation:
    """The configured load step on the two-state drivetrain fed by the ideal source ``Voc``."""
    sys = model.drivetrain_only(p, include_Rs=include_Rs)
    Voc = p.battery.Voc
    t = model.time_grid(s["horizon_s"], s["dt_s"], [s["t_step_s"]])
    u = model.step_inputs(t, Voc, s["T_load_before_Nm"], s["T_load_step_Nm"], s["t_step_s"])
    if s["start"] == "paper":
        x0 = np.array([p.initial_state.ia, p.initial_state.wm])
    else:
        x0, _ = model.equilibrium(sys, np.array([Voc, s["T_load_before_Nm"]]))
    return model.simulate(sys, t, u, x0)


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
                entry = {"value": v, "modes": _Modes(model.unified(pv, "paper"))}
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

    # 6.2-c / 6.2-d: capacitor voltage, both formulations (Vc means a different voltage in each).
    # Vc is a capacitor voltage: continuous, it cannot jump.  "Immediate" is judged against the
    # current that causes it: the share of Vc's eventual change (to the equilibrium under the new
    # load) done by the time ia has completed 90 % of its rise.
    t_cur = c.t_step + t90 if np.isfinite(t90) else float(t[-1])
    for f in model.FORMULATIONS:
        simf = c.step(f)
        tf, vc, vt = simf.t, simf["Vc"], simf["Vterm"]
        vc0, vt0 = _at(tf, vc, c.t_step), _at(tf, vt, c.t_step)
        x_eq, _ = model.equilibrium(c.sys[f], np.array([p.battery.Voc, s["T_load_step_Nm"]]),
                                    {"SOC": p.initial_state.SOC})
        eventual = float(x_eq[0] - vc0)
        done = (_at(tf, vc, t_cur) - vc0) / eventual if eventual else 0.0
        dvc10 = _at(tf, vc, c.t_step + IMMEDIATE_WINDOW_S) - vc0
        dvt10 = _at(tf, vt, c.t_step + IMMEDIATE_WINDOW_S) - vt0
        falls = eventual < 0
        meaning = ("Vc is the internal-node (capacitor-to-ground) voltage" if f == "paper" else
                   "Vc is the RC-pair (polarisation) voltage, which rises while discharging; the internal "
                   "node Voc - Vc is what drops")
        if done >= IMMEDIATE_SHARE:
            v = REPRODUCED if falls else PARTLY
        else:
            v = CONTRADICTED
        rows.append(_row(
            "6.2-c", "6.2", "The battery capacitor voltage shows an immediate drop due to increased current draw.",
            f"share of Vc's eventual change (to the equilibrium under the new load) completed when ia has completed "
            f"90 % of its rise >= {IMMEDIATE_SHARE} and Vc falls (reproduced); as fast but Vc rises (partly); "
            "otherwise contradicted (Vc is a capacitor voltage: it lags the current, it cannot jump)",
            done, IMMEDIATE_SHARE, v, f,
            f"when ia has done 90 % of its rise ({_g(t_cur - c.t_step)} s after the step) Vc has done "
            f"{_g(100 * done)} % of its eventual {_g(eventual)} V change; within {IMMEDIATE_WINDOW_S * 1e3:g} ms Vc "
            f"moves {_g(dvc10)} V while the terminal voltage moves {_g(dvt10)} V; {meaning}."))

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
            f"share of Vc's eventual change still to come when ia has completed 90 % of its rise >= {SLOW_SHARE} and "
            "the electrochemical time constant exceeds the slowest drivetrain one, Vc decreasing (reproduced); the "
            "same with Vc increasing (partly); otherwise contradicted",
            rest, SLOW_SHARE, v, f,
            f"{_g(100 * rest)} % of Vc's {_g(eventual)} V change comes after the current has settled, with the "
            f"electrochemical time constant {_g(tau_ec)} s (slowest drivetrain {_g(1.0 / c.modes.drivetrain_min_decay)}"
            f" s); {meaning}."))

    # 6.2-e: speed drops and settles
    drop = m["speed_drop_rad_s"]
    wm = sim["wm"]
    tail = abs(float(wm[-1]) - _at(t, wm, t[-1] - SETTLE_TAIL_S))
    frac = tail / abs(drop) if drop else math.inf
    x_eq, _ = model.equilibrium(c.sys["paper"], np.array([p.battery.Voc, s["T_load_step_Nm"]]))
    settled = drop > 0 and frac <= SETTLED_FRACTION
    if settled:
        v = REPRODUCED
    elif drop > 0:
        v = PARTLY
    else:
        v = CONTRADICTED
    rows.append(_row(
        "6.2-e", "6.2", "The speed instantly drops upon load application and settles to a new steady-state value.",
        f"speed drop > 0 and |wm(end) - wm(end - {SETTLE_TAIL_S:g} s)| / drop <= {SETTLED_FRACTION} (settled "
        "within the horizon): reproduced; drops but not settled: partly; no drop: contradicted",
        min(frac, 1e6), SETTLED_FRACTION, v, "both",
        f"wm drops by {_g(drop)} rad/s (initial slope -delta_T/Jeq = {_g(-dT / p.drivetrain.Jeq)} rad/s^2) and "
        f"moves {_g(tail)} rad/s in the last {SETTLE_TAIL_S:g} s; the full equilibrium, once the RC mode "
        f"(tau {_g(float(c.modes.electrochemical['time_constant_s']))} s) settles, is {_g(x_eq[2])} rad/s."))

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

    # 6.3-b: bandwidth Voc -> wm, both formulations
    b = c.bode
    omega = np.logspace(np.log10(b["omega_min_rad_s"]), np.log10(b["omega_max_rad_s"]), int(b["points"]))
    w_em = float(c.modes.electromechanical["natural_freq_rad_s"])
    tau_th = c.p.battery.Rth * c.p.battery.Cth
    bws = {}
    for f in model.FORMULATIONS:
        sys = c.sys[f]
        try:
            bw = model.bandwidth(sys, "Voc", "wm")
        except ValueError as err:  # no DC gain or no -3 dB point: not measurable
            rows.append(_row("6.3-b", "6.3", "Voc -> wm bandwidth defines how quickly the system responds to "
                             "control inputs.", f"not testable: {err}", None, None, NOT_TESTABLE, f, str(err)))
            continue
        bws[f] = bw
        g0 = abs(model.dc_gain(sys, "Voc", "wm"))
        mag = np.abs(evaluate(minimal_channel(sys, "Voc", "wm"), 1j * omega))
        peak_db = 20 * np.log10(mag.max() / g0)
        ratio = bw / w_em if np.isfinite(bw) else 0.0
        ok = 1 / BANDWIDTH_FACTOR <= ratio <= BANDWIDTH_FACTOR
        inside = b["omega_min_rad_s"] <= bw <= b["omega_max_rad_s"]
        rows.append(_row(
            "6.3-b", "6.3", "Bode plots from Voc to wm determine the system bandwidth, which defines how quickly "
            "the system can respond to changes in control inputs.",
            f"Voc -> wm -3 dB bandwidth / natural frequency of the electromechanical mode within "
            f"[1/{BANDWIDTH_FACTOR:g}, {BANDWIDTH_FACTOR:g}] (the bandwidth measures the drivetrain's response speed)",
            ratio, 1 / BANDWIDTH_FACTOR, REPRODUCED if ok else CONTRADICTED, f,
            f"bandwidth {_g(bw)} rad/s vs electromechanical mode {_g(w_em)} rad/s and 1/(Rth Cth) = "
            f"{_g(1 / tau_th)} rad/s (bandwidth x Rth Cth = {_g(bw * tau_th)}); peak |G|/|G(0)| on the Bode grid "
            f"{_g(peak_db)} dB; {'inside' if inside else 'outside'} the configured grid."
            + (" Voc enters only through the Rth Cth low-pass (dVc/dt), so the corner is the RC filter's."
               if f == "paper" else " Voc reaches the terminals directly.")))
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
    dts = _drivetrain_step(c.p, c.s, include_Rs=True)
    osc_rs = _ia_metrics(dts.t, dts["ia"], c.t_step)["ia_oscillation_count"]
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

    # (ii) Rth -> voltage sag (transient, on the configured horizon) and electrical damping
    sw = c.sweep("Rth_Ohm")
    rth = c.sweeps["Rth_Ohm"]
    sag = np.array([e["metrics"]["vterm_sag_V"] for e in sw])
    ok, change = _trend(sag, +1, minimum=SAG_AMPLIFIED)
    if ok:
        v = REPRODUCED
    elif _monotone(sag, +1) and sag[-1] > sag[0]:
        v = PARTLY
    else:
        v = CONTRADICTED
    dI = c.s["T_load_step_Nm"] - c.s["T_load_before_Nm"]
    rows.append(_row(
        "6.4.3-b", "6.4.3", "Higher internal resistance Rth amplifies voltage sag.",
        f"terminal-voltage sag after the load step (within the configured horizon) increases monotonically over the "
        f"Rth sweep by >= {100 * SAG_AMPLIFIED:g} % (reproduced); increases but by less (partly); else contradicted",
        change, SAG_AMPLIFIED, v, "both",
        f"Rth {_g(rth[0])} -> {_g(rth[-1])} Ohm: sag {', '.join(_g(x) for x in sag)} V (relative change "
        f"{_g(change)}); the static sag (Rs+Rth)*delta_I would go {_g((c.p.battery.Rs + rth[0]) * dI / c.p.drivetrain.Kt)}"
        f" -> {_g((c.p.battery.Rs + rth[-1]) * dI / c.p.drivetrain.Kt)} V but needs ~Rth*Cth "
        f"({_g(rth[0] * c.p.battery.Cth)}-{_g(rth[-1] * c.p.battery.Cth)} s) to build up."))

    zeta = {k: np.array([e["modes"].drivetrain_min_damping for e in c.sweep(k)]) for k in ("Rth_Ohm", "Rs_Ohm")}
    decay = {k: np.array([e["modes"].drivetrain_min_decay for e in c.sweep(k)]) for k in ("Rth_Ohm", "Rs_Ohm")}
    over = {k: np.array([e["metrics"]["overshoot_pct"] for e in c.sweep(k)]) for k in ("Rth_Ohm", "Rs_Ohm")}
    z_ok, z_ch = {}, {}
    for k in zeta:
        z_ok[k], z_ch[k] = _trend(zeta[k], -1)

    def _zeta_text(k):
        vals = c.sweeps[k]
        return (f"{k.split('_')[0]} {_g(vals[0])} -> {_g(vals[-1])} Ohm: min drivetrain damping "
                f"{', '.join(_g(x) for x in zeta[k])} (relative decrease {_g(z_ch[k])}), slowest drivetrain decay "
                f"{_g(decay[k][0])} -> {_g(decay[k][-1])} 1/s")

    rows.append(_row(
        "6.4.3-c", "6.4.3", "Higher Rth (amplifying voltage sag) indirectly reduces electrical damping in the drivetrain.",
        f"min damping ratio of the drivetrain modes decreases monotonically over the Rth sweep by >= "
        f"{100 * TREND_REL:g} % (relative)",
        z_ch["Rth_Ohm"], TREND_REL, REPRODUCED if z_ok["Rth_Ohm"] else CONTRADICTED, "both",
        _zeta_text("Rth_Ohm") + "."))

    n_ok = sum(z_ok.values())
    rows.append(_row(
        "6.4.3-d", "6.4.3", "The electromechanical pole pair becomes less damped as battery impedance increases.",
        f"min damping ratio of the drivetrain modes decreases monotonically by >= {100 * TREND_REL:g} % over both the "
        "Rs and the Rth sweeps (reproduced), over one (partly), over neither (contradicted); measured: the smaller "
        "of the two relative decreases",
        min(z_ch.values()), TREND_REL, {2: REPRODUCED, 1: PARTLY, 0: CONTRADICTED}[n_ok], "both",
        _zeta_text("Rs_Ohm") + "; " + _zeta_text("Rth_Ohm") + "."))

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

    # (a) regen: Vc rises, current reverses; per formulation (Vc's meaning)
    for f in model.FORMULATIONS:
        mr = c.metrics(f, "regen")
        reversed_ = mr["final_current_A"] < 0  # the current flows into the battery: it charges
        dvc = mr["vc_change_V"]
        n = int(reversed_) + int(dvc > 0)
        rows.append(_row(
            "6.4.4-a", "6.4.4", "During regenerative operation the motor injects energy back into the battery, "
            "resulting in a rise in capacitor voltage and reversal of current direction.",
            "under the configured regen step: Vc(end) - Vc(before) > 0 and ia(end) < 0, i.e. the battery charges (both: "
            "reproduced; one: partly; none: contradicted); measured: the change of Vc [V]",
            dvc, 0.0, {2: REPRODUCED, 1: PARTLY, 0: CONTRADICTED}[n], f,
            f"T_load {_g(c.r['T_load_before_Nm'])} -> {_g(c.r['T_load_step_Nm'])} N m: ia {_g(mr['initial_current_A'])} "
            f"-> {_g(mr['final_current_A'])} A, Vc changes by {_g(dvc)} V"
            + ("" if f == "paper" else f" (here Vc is the RC-pair voltage; the internal node Voc - Vc changes by "
                                       f"{_g(-dvc)} V)")
            + "."))

    if not (dm and dr):
        for cid in ("6.4.4-b", "6.4.4-c"):
            rows.append(_row(cid, "6.4.4", "Regen vs motoring asymmetry (trajectories / energy).",
                             "not testable: the configured motoring or regen step has zero size", None, None,
                             NOT_TESTABLE, "both", f"delta_T motoring {_g(dm)} N m, regen {_g(dr)} N m."))
        return rows

    # (b) trajectories: mirror image of motoring about the unstepped baseline (superposition)
    worst, where = 0.0, ""
    for f in model.FORMULATIONS:
        base, mot, reg = c.step(f, "baseline"), c.step(f, "motoring"), c.step(f, "regen")
        for name in ("Vc", "ia", "wm", "SOC", "Vterm"):
            d_m, d_r = mot[name] - base[name], reg[name] - base[name]
            scale = np.max(np.abs(d_m))
            if scale == 0:
                continue
            dev = float(np.max(np.abs(d_r - k * d_m)) / scale)
            if dev >= worst:
                worst, where = dev, f"{name} ({f})"
    rows.append(_row(
        "6.4.4-b", "6.4.4", "The transient response during regenerative braking differs noticeably from motoring "
        "operation, particularly in the voltage and current trajectories.",
        f"max over Vc, ia, wm, SOC, Vterm and both formulations of max|d_regen - k d_motoring| / max|d_motoring|, "
        f"d = response minus the unstepped baseline, k = delta_T_regen / delta_T_motoring; >= {MIRROR_ASYMMETRY} "
        "means the trajectories differ (reproduced), below: they are scaled mirror images (contradicted)",
        worst, MIRROR_ASYMMETRY, REPRODUCED if worst >= MIRROR_ASYMMETRY else CONTRADICTED, "both",
        f"largest mirror deviation {_g(worst)} of the excursion, in {where} (k = {_g(k)}); a linear model obeys "
        "superposition, so the regen excursion is k times the motoring one up to rounding."))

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
    z_dt, z_uni = c.modes_dt.drivetrain_min_damping, c.modes.drivetrain_min_damping
    ratio = dec_dt / dec_uni
    opt_decay = ratio >= 1 + MARGIN_REL
    opt_zeta = z_dt >= z_uni + MARGIN_REL * z_uni
    n = int(opt_decay) + int(opt_zeta)
    rows.append(_row(
        "6.4.5-a", "6.4.5", "Ignoring electrochemical (battery) dynamics can lead to overly optimistic stability "
        "margins.",
        f"drivetrain_only vs unified drivetrain modes: slowest decay rate ratio dt/unified >= {1 + MARGIN_REL:g} "
        f"and min damping ratio dt >= unified x {1 + MARGIN_REL:g} (both optimistic: reproduced; one: partly; "
        "neither: contradicted); measured: the decay-rate ratio",
        ratio, 1 + MARGIN_REL, {2: REPRODUCED, 1: PARTLY, 0: CONTRADICTED}[n], "both",
        f"slowest drivetrain decay {_g(dec_dt)} 1/s (drivetrain only) vs {_g(dec_uni)} 1/s (unified); min damping "
        f"{_g(z_dt)} vs {_g(z_uni)}; the unified model also has the slow RC pole "
        f"{_g(float(c.modes.electrochemical['real']))} 1/s."))

    m_uni = c.metrics("paper")
    dts = _drivetrain_step(c.p, c.s)
    m_dt = _ia_metrics(dts.t, dts["ia"], c.t_step)
    ex_uni = abs(m_uni["peak_current_A"] - m_uni["final_current_A"])
    ex_dt = abs(m_dt["peak_current_A"] - m_dt["final_current_A"])
    ratio = abs(m_uni["peak_current_A"]) / abs(m_dt["peak_current_A"]) if m_dt["peak_current_A"] else 1e6
    higher_peak = ratio >= 1 + STRESS_REL
    higher_excess = ex_uni > ex_dt * (1 + STRESS_REL) + 1e-9 * max(abs(m_uni["final_current_A"]), 1.0)
    n = int(higher_peak) + int(higher_excess)
    rows.append(_row(
        "6.4.5-b", "6.4.5", "Ignoring battery dynamics leads to inaccurate prediction of (underestimates) current "
        "stress during sudden torque demands.",
        f"after the configured load step, each model from its own equilibrium: |peak ia| unified / drivetrain_only "
        f">= {1 + STRESS_REL:g} and the transient excess |peak - final| is larger in the unified model (both: "
        "reproduced; one: partly; neither: contradicted); measured: the peak ratio",
        min(ratio, 1e6), 1 + STRESS_REL, {2: REPRODUCED, 1: PARTLY, 0: CONTRADICTED}[n], "both",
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


def main(config: dict[str, Any], out_csv: str) -> None:
    """Compute the claims table at the configured parameters and write it to ``out_csv``."""
    common.write_csv(compute(common.parameters(config), config), out_csv)


if __name__ == "__main__":  # pragma: no cover - Snakemake calls main()
    import sys

    main(common.load_config(sys.argv[1]), sys.argv[2])
