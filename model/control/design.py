"""Controller design on a model: the design model (the plant with its modulator, linearised at the
operating point), the PI rule and the LQR (:mod:`model.control` has the rules)."""

from __future__ import annotations

from dataclasses import dataclass, field

import control as ct
import numpy as np

from ..core.compose import compose
from ..core.parameters import Parameters
from ..core.equilibria import linearize
from ..core.system import System
from .blocks import (DC_FILTER_TAU, DEFAULTS, DESIGNS, LQR_WEIGHTS, PLANT_CONNECTIONS, OperatingPoint, check_choice,
                     modulator, operating_point, plant_parts, tuning)

__all__ = ["Design", "design_model", "design_pi", "design_lqr", "design", "modulated_plant", "plant_state", "va_cmd"]


# ---------------------------------------------------------------------------- designs
@dataclass(frozen=True)
class Design:
    """A controller designed on one model: ``kind`` (:data:`DESIGNS`), ``designed_on`` (:data:`PLANTS`),
    ``rule`` (:data:`DUTY_RULES`), the operating point it was designed at, its gains, and for the LQR
    the design model's matrices and the Riccati solution (for checks)."""

    kind: str
    designed_on: str
    rule: str
    op: OperatingPoint
    gains: dict
    V_nominal: float
    tau_f: float
    formulation: str = "thevenin"
    extra: dict = field(default_factory=dict, compare=False, repr=False)


def modulated_plant(p, plant, rule, formulation, tau_f):
    parts = plant_parts(p, plant, formulation) + [modulator(rule, p.battery.Voc, tau_f)]
    conns = PLANT_CONNECTIONS + [("inverter.duty_cmd", "modulator.duty_cmd"), ("modulator.Vdc", "dc.Vterm")]
    outputs = {"ia": "drivetrain.ia", "wm": "drivetrain.wm", "Vterm": "dc.Vterm"}
    return compose(parts, conns, {"Voc": "dc.Voc", "T_load": "drivetrain.T_load", "Va_cmd": "modulator.Va_cmd"},
                   outputs, name=f"{plant}_{rule}")


def plant_state(sys, op: OperatingPoint, rule: str) -> np.ndarray:
    vals = {"ia": op.ia, "wm": op.wm, "Vc": op.Vc, "SOC": op.SOC, "Vf": op.Vterm}
    return np.array([vals[n] for n in sys.state_labels])


def va_cmd(op: OperatingPoint, rule: str, V_nominal: float) -> float:
    return op.duty * (V_nominal if rule == "nominal" else op.Vterm)


def design_model(p: Parameters, plant: str, rule: str, wm: float, T_load: float, formulation: str = "thevenin",
                 tau_f: float = DC_FILTER_TAU) -> tuple[System, OperatingPoint]:
    """The design model (module docstring): the plant with its modulator linearised at the operating
    point; inputs ``Voc, T_load, Va_cmd``, outputs ``ia, wm, Vterm``; with the operating point."""
    op = operating_point(p, plant, wm, T_load, formulation)
    sys = modulated_plant(p, plant, rule, formulation, tau_f)
    x0 = plant_state(sys, op, rule)
    u0 = np.array([op.Voc, T_load, va_cmd(op, rule, p.battery.Voc)])
    return linearize(sys, x0, u0, name=f"design_{plant}_{rule}"), op


def design_pi(p: Parameters, designed_on: str, rule: str, wm: float, T_load: float, formulation: str = "thevenin",
              current_bandwidth_factor: float = 10.0, speed_separation: float = 50.0,
              tau_f: float = DC_FILTER_TAU) -> Design:
    """Rule (a) of the module docstring on the design model of ``designed_on``."""
    lin, op = design_model(p, designed_on, rule, wm, T_load, formulation, tau_f)
    names = list(lin.state_labels)
    A, B = np.asarray(lin.A), np.asarray(lin.B)
    i, w = names.index("ia"), names.index("wm")
    b_i = B[i, 2]
    a_ii, a_iw, k_m = A[i, i], A[i, w], A[w, i]
    base = tuning(p.drivetrain.La, p.drivetrain.Ra, p.drivetrain.Jeq, current_bandwidth_factor, speed_separation)
    wc_i, wc_w = base["wc_i"], base["wc_w"]
    g = {"wc_i": wc_i, "wc_w": wc_w, "Kp_i": wc_i / b_i, "Ki_i": -a_ii * wc_i / b_i, "Kff": -a_iw / b_i,
         "Kp_w": wc_w / k_m, "Ki_w": wc_w ** 2 / (4 * k_m), "Tt_i": 1.0 / wc_i, "Tt_w": 1.0 / wc_w}
    return Design("pi", designed_on, rule, op, g, p.battery.Voc, tau_f, formulation)


def design_lqr(p: Parameters, designed_on: str, rule: str, wm: float, T_load: float, formulation: str = "thevenin",
               weights: dict | None = None, tau_f: float = DC_FILTER_TAU, Tt: float | None = None) -> Design:
    """Rule (b) of the module docstring: ``control.lqr`` on the augmented design model."""
    w = {**LQR_WEIGHTS, **(weights or {})}
    lin, op = design_model(p, designed_on, rule, wm, T_load, formulation, tau_f)
    names = [n for n in lin.state_labels if n != "SOC"]
    keep = [list(lin.state_labels).index(n) for n in names]
    A = np.asarray(lin.A)[np.ix_(keep, keep)]
    b = np.asarray(lin.B)[keep, 2:3]
    n = len(names)
    Aa = np.zeros((n + 1, n + 1))
    Aa[:n, :n] = A
    Aa[n, names.index("wm")] = -1.0                       # dxi/dt = wm_ref - wm (deviations: -dwm)
    Ba = np.vstack([b, [[0.0]]])
    q = np.zeros(n + 1)
    q[names.index("ia")] = 1 / w["ia_max_A"] ** 2
    q[names.index("wm")] = 1 / w["wm_max_rad_s"] ** 2
    q[n] = 1 / w["xi_max_rad"] ** 2
    Q, R = np.diag(q), np.array([[1 / w["Va_max_V"] ** 2]])
    K, S, E = ct.lqr(Aa, Ba, Q, R)
    K = np.asarray(K).ravel()
    gains = {"K": {nm: float(K[j]) for j, nm in enumerate(names)}, "kI": float(-K[n]),
             "K_ref": float(K[names.index("wm")]),
             "Tt": float(Tt if Tt is not None else 1.0 / tuning(p.drivetrain.La, p.drivetrain.Ra, p.drivetrain.Jeq)["wc_w"])}
    extra = {"A_aug": Aa, "B_aug": Ba, "Q": Q, "R": R, "S": np.asarray(S), "E": np.asarray(E), "states": names + ["xi"],
             "weights": w}
    return Design("lqr", designed_on, rule, op, gains, p.battery.Voc, tau_f, formulation, extra)


def design(kind: str, p: Parameters, designed_on: str, rule: str, wm: float, T_load: float,
           formulation: str = "thevenin", settings: dict | None = None) -> Design:
    """:func:`design_pi` or :func:`design_lqr` with the study settings' keys
    (``current_bandwidth_factor``, ``speed_separation``, ``dc_filter_tau_s``, ``lqr``)."""
    check_choice("design", kind, DESIGNS)
    s = settings or {}
    tau_f = s.get("dc_filter_tau_s", DC_FILTER_TAU)
    factor = s.get("current_bandwidth_factor", DEFAULTS["current_bandwidth_factor"])
    separation = s.get("speed_separation", DEFAULTS["speed_separation"])
    if kind == "pi":
        return design_pi(p, designed_on, rule, wm, T_load, formulation, factor, separation, tau_f)
    Tt = 1.0 / tuning(p.drivetrain.La, p.drivetrain.Ra, p.drivetrain.Jeq, factor, separation)["wc_w"]
    return design_lqr(p, designed_on, rule, wm, T_load, formulation, s.get("lqr"), tau_f, Tt)


