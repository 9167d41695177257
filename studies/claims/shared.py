"""What every section of the claims audit shares: the columns and verdicts, the thresholds, the
row record :class:`Claim`, the modes selections :class:`Modes` and the per-run :class:`Context`.

The thresholds are judgement calls, stated in every row's ``test`` text; they live here, in one
place, so a reader can see all of them at once (``docs/claims.md``, "Caveats").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.optimize

import model
from model.analysis.frequency import evaluate, minimal_channel
from model.analysis.modes import ORIGIN_TOL, REAL_TOL, drivetrain_pair, pair_damping_ratio
from model.analysis.transient import load_step_response, step_metrics
from studies import common

__all__ = ["COLUMNS", "VERDICTS", "REPRODUCED", "PARTLY", "CONTRADICTED", "NOT_TESTABLE", "FORMULATIONS",
           "Claim", "Modes", "Context", "g", "poles_str", "at", "b_entry", "NODE_TEXT", "resonant_peak_db",
           "step_overshoot_pct", "trend_word"]

COLUMNS = ["id", "section", "claim", "test", "measured", "threshold", "verdict", "formulation", "evidence"]
REPRODUCED, PARTLY, CONTRADICTED, NOT_TESTABLE = "reproduced", "partly", "contradicted", "not testable"
VERDICTS = (REPRODUCED, PARTLY, CONTRADICTED, NOT_TESTABLE)
#: ``both``: the quantity is the same in the two formulations (poles, ia, wm, SOC, Vterm at constant Voc)
FORMULATIONS = (*model.FORMULATIONS, "both")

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
#: after a Voc step, model.analysis.transient.rise_time) lies within [1/BANDWIDTH_FACTOR, BANDWIDTH_FACTOR]
#: (1 for a first-order lag); the two formulations' bandwidths "agree" within the same factor
BANDWIDTH_FACTOR = 2.0
#: the size of the Voc step of that rise time (relative; the model is linear)
VOC_STEP_REL = 0.01
#: 6.3-b, per formulation: the bandwidth "defines how quickly the system responds" when 1/bandwidth
#: predicts t63 to within this relative error (|bandwidth x t63 - 1|; 0 for a first-order lag) ...
RESPONSE_TIME_TOL = 0.25
#: ... and the channel is first-order-like: no resonant peak of |G(jw)| above |G(0)| by more than this [dB]
FIRST_ORDER_PEAK_DB = 0.1
#: ... and no visible overshoot [%] of wm after the Voc step (a first-order lag has none)
FIRST_ORDER_OVERSHOOT_PCT = 1.0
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
#: tolerance of the monotonicity checks (relative to the range of the swept quantity)
MONO_TOL = 1e-9
#: a relative deviation below this is rounding (reported as such in evidence text, never as a noisy number).
#: The deviations it screens are differences of nearly equal energies, each a sum of ~1e4-1e5
#: float64 terms (the regen mirror: 1e-15 to 2e-12 depending on how the trajectory's rounding
#: falls), 10 orders of magnitude below the effects the claims test (1e-2); 1e-12 was too tight:
#: a change of the simulator's summation order moved a value from 8e-13 to 1.7e-12.
ROUNDING = 1e-10

THRESHOLDS = ("IMMEDIATE_SHARE", "IMMEDIATE_WINDOW_S", "VISIBLE_OVERSHOOT_PCT", "SOC_QUASI_CONSTANT", "SLOW_SHARE",
              "BANDWIDTH_FACTOR", "VOC_STEP_REL", "RESPONSE_TIME_TOL", "FIRST_ORDER_PEAK_DB",
              "FIRST_ORDER_OVERSHOOT_PCT", "ALTERED_SHIFT", "INTERACTION_SHIFT", "WEAK_INTERACTION_SHIFT",
              "SCALE_SEPARATION", "LONGER_TIME_CONSTANT", "TREND_REL", "OVERSHOOT_TREND_PP", "SAG_AMPLIFIED",
              "MIRROR_ASYMMETRY", "ENERGY_ASYMMETRY", "ENERGY_ASYMMETRY_MIN", "MARGIN_REL", "STRESS_REL", "MONO_TOL")

NODE_TEXT = ("evaluated on the internal node voltage (Vc in the paper's formulation, Voc - Vc in the Thevenin "
             "one, where the state Vc is the RC-pair voltage)")


# ---------------------------------------------------------------------------- the row record
@dataclass(frozen=True)
class Claim:
    """One tested claim, one row of ``tables/claims.csv`` (:data:`COLUMNS`, in that order).

    ``claim`` is the paper's words, ``test`` what was computed and the pass rule, ``evidence`` a
    sentence with the computed numbers.  ``measured`` and ``threshold`` are finite numbers, or both
    ``None`` exactly when the verdict is "not testable" (the table never holds inf); checked here.
    """

    id: str
    section: str
    claim: str
    test: str
    measured: float | None
    threshold: float | None
    verdict: str
    formulation: str = "both"
    evidence: str = ""

    def __post_init__(self):
        if self.verdict not in VERDICTS:
            raise ValueError(f"{self.id}: verdict {self.verdict!r} is not one of {VERDICTS}")
        if self.formulation not in FORMULATIONS:
            raise ValueError(f"{self.id}: formulation {self.formulation!r} is not one of {FORMULATIONS}")
        if not self.id.startswith(f"{self.section}-"):
            raise ValueError(f"{self.id}: not in section {self.section}")
        if self.verdict == NOT_TESTABLE:
            if self.measured is not None or self.threshold is not None:
                raise ValueError(f"{self.id}: 'not testable' has no measured value or threshold")
        elif (self.measured is None or self.threshold is None
              or not (np.isfinite(self.measured) and np.isfinite(self.threshold))):
            raise ValueError(f"{self.id}: measured {self.measured!r} and threshold {self.threshold!r} must be finite")

    def row(self) -> dict[str, Any]:
        """The table row: blanks (NaN) only for "not testable"; ``-0.0`` written as ``0.0``."""
        return {"id": self.id, "section": self.section, "claim": self.claim, "test": self.test,
                "measured": float(self.measured) + 0.0 if self.measured is not None else math.nan,
                "threshold": float(self.threshold) if self.threshold is not None else math.nan,
                "verdict": self.verdict, "formulation": self.formulation, "evidence": self.evidence}


# ---------------------------------------------------------------------------- small helpers
def g(x: float) -> str:
    """Compact number for evidence sentences."""
    return f"{x + 0.0:.4g}"


def poles_str(lam) -> str:
    """Poles as ``[re, re+imj, ...]`` for evidence sentences."""
    out = []
    for l in lam:
        if abs(l.imag) > REAL_TOL * max(abs(l), 1.0):
            out.append(f"{l.real:.4g}{'+' if l.imag >= 0 else '-'}{abs(l.imag):.4g}j")
        else:
            out.append(f"{l.real:.4g}")
    return "[" + ", ".join(out) + "]"


def at(t: np.ndarray, y: np.ndarray, when: float) -> float:
    """``y`` at time ``when`` [s], linearly interpolated on the samples ``t``."""
    return float(np.interp(when, t, y))


def b_entry(sys, state: str, input: str) -> float:
    """The entry of ``sys.B`` that feeds ``input`` into ``d(state)/dt``, by signal name: e.g.
    ``b_entry(sys, "wm", "T_load")`` = -1/Jeq [1/(kg m^2)]."""
    return float(np.asarray(sys.B, float)[list(sys.state_labels).index(state), list(sys.input_labels).index(input)])


def trend_word(change: float, rel: float) -> str:
    """``rises`` / ``falls`` / ``flat`` for a signed relative change ``change`` (positive: rises),
    ``flat`` when ``|change| < rel``; ``undefined`` for nan."""
    if not np.isfinite(change):
        return "undefined"
    return "flat" if abs(change) < rel else "rises" if change > 0 else "falls"


# ---------------------------------------------------------------------------- analysis
# Model analysis used by 6.3-b, in model/ next to what it extends.
from model.analysis.frequency import PEAK_POINTS_PER_DECADE, resonant_peak_db  # noqa: E402
from model.analysis.transient import OVERSHOOT_POINTS_PER_DECADE, step_overshoot_pct  # noqa: E402


# ---------------------------------------------------------------------------- modes
class Modes:
    """The modes table of a model with the selections the claims need (never by position).

    ``drivetrain``: the two rows of :func:`model.analysis.modes.drivetrain_pair` (the one rule, shared with
    :func:`model.analysis.modes.drivetrain_damping_ratio`); ``electrochemical``: the dynamic mode with the
    largest ``Vc`` participation (``None`` without ``Vc``); ``electromechanical``: the drivetrain
    mode with the largest ``wm`` participation.
    """

    def __init__(self, sys):
        self.sys = sys
        self.df = df = model.modes(sys)
        self.dynamic = df[df["natural_freq_rad_s"] > ORIGIN_TOL]
        self.n_origin = int((df["natural_freq_rad_s"] <= ORIGIN_TOL).sum())
        self.drivetrain = drivetrain_pair(sys, df)
        if "participation_Vc" in self.dynamic:
            self.electrochemical = self.dynamic.loc[self.dynamic["participation_Vc"].idxmax()]
        else:
            self.electrochemical = None
        self.electromechanical = self.drivetrain.loc[self.drivetrain["participation_wm"].idxmax()]

    @staticmethod
    def poles(df) -> np.ndarray:
        return (df["real"] + 1j * df["imag"]).to_numpy()

    @property
    def drivetrain_poles(self) -> np.ndarray:
        return self.poles(self.drivetrain)

    @property
    def drivetrain_min_damping(self) -> float:
        """The smaller per-pole damping ratio of the drivetrain pair (1 for real poles)."""
        return float(self.drivetrain["damping_ratio"].min())

    @property
    def drivetrain_zeta(self) -> float:
        """The drivetrain-pair damping ratio ``-(l1 + l2) / (2 sqrt(l1 l2))``, the value of
        :func:`model.analysis.modes.drivetrain_damping_ratio`: < 1 for a complex pair, > 1 for two real poles
        (growing as they split); ``nan`` when ``l1 l2 <= 0`` (a pole at or right of the origin)."""
        return pair_damping_ratio(*self.drivetrain_poles)

    @property
    def drivetrain_min_decay(self) -> float:
        """The slowest decay rate of the drivetrain pair [1/s]."""
        return float((-self.drivetrain["real"]).min())

    @property
    def complex_dynamic(self):
        d = self.dynamic
        return d[d["imag"].abs() > REAL_TOL * d["natural_freq_rad_s"]]


# ---------------------------------------------------------------------------- context
#: pole-migration config keys -> parameter symbols
SWEEP_SYMBOLS = {"Cth_F": "Cth", "Rth_Ohm": "Rth", "Rs_Ohm": "Rs"}


class Context:
    """Everything the claims share, computed once per ``compute`` call (simulations cached).

    ``settings`` is the pipeline config's ``studies`` section: ``step_load``, ``regen`` (through
    :func:`studies.common.step_settings`), ``bode`` and ``pole_migration``.
    """

    def __init__(self, p: model.Parameters, settings: dict[str, Any]):
        self.p = p
        self.settings = settings
        self.s = common.step_settings({"studies": settings}, "step_load")
        self.r = common.step_settings({"studies": settings}, "regen")
        self.bode = settings["bode"]
        self.sweeps = {k: sorted(float(v) for v in settings["pole_migration"][k]) for k in SWEEP_SYMBOLS}
        self.t_step = float(self.s["t_step_s"])
        self.sys = {f: model.unified(p, f) for f in model.FORMULATIONS}
        self.modes = Modes(self.sys["paper"])
        self.modes_dt = Modes(model.drivetrain_only(p))
        self.modes_dt_rs = Modes(model.drivetrain_only(p, include_Rs=True))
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

    def drivetrain_step(self, include_Rs: bool = False) -> model.Simulation:
        """The configured load step on the two-state drivetrain fed by the ideal source ``Voc``
        (:func:`model.analysis.transient.load_step_response`), from the configured ``start``: the paper's
        initial ``ia``, ``wm``, or the equilibrium under the pre-step load."""
        key = ("drivetrain", include_Rs)
        if key not in self._sims:
            s, p = self.s, self.p
            sys = model.drivetrain_only(p, include_Rs=include_Rs)
            x0 = (np.array([getattr(p.initial_state, n) for n in sys.state_labels]) if s["start"] == "paper"
                  else None)
            self._sims[key] = load_step_response(
                sys, Voc=p.battery.Voc, T_before=s["T_load_before_Nm"], T_after=s["T_load_step_Nm"],
                t_step=s["t_step_s"], horizon=s["horizon_s"], dt=s["dt_s"], x0=x0)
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
        """Per value of a pole-migration sweep (validated, :meth:`model.Parameters.replace`): the
        parameters, the modes and, for Rth and Rs, the configured load step's metrics."""
        key = ("sweep", name)
        if key not in self._sims:
            out = []
            for v in self.sweeps[name]:
                pv = self.p.replace(**{SWEEP_SYMBOLS[name]: v})
                same = pv == self.p            # the configured value: reuse the model, modes and load step
                entry = {"value": v, "p": pv, "modes": self.modes if same else Modes(model.unified(pv, "paper"))}
                if name != "Cth_F":
                    sim = self.step("paper") if same else common.step_simulation(pv, "paper", self.s)
                    entry["metrics"] = step_metrics(sim, self.t_step)
                out.append(entry)
            self._sims[key] = out
        return self._sims[key]

# ---------------------------------------------------------------------------- 6.4.5-d (closed-loop margins)
#: the closed-loop margins 6.4.5-d compares (keys of model.control.margins): gain [dB], phase [deg], delay [s] and
#: vector margin min |1 + L|; a margin of the drivetrain-only evaluation counts as optimistic when it is at least
#: (1 + MARGIN_REL) times the unified one (an infinite gain margin against a finite one counts)
CONTROL_MARGINS = ("gain_margin_db", "phase_margin_deg", "delay_margin_s", "stability_margin")
#: 6.4.5-d is reproduced when this share of the (duty rule, margin) pairs is optimistic (all of them)
CONTROL_OPTIMISTIC_SHARE = 1.0
