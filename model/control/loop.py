"""Closed-loop speed control of the paper's plant (issue 13): controllers as subsystems, designed on one
model and evaluated on another.

The plant (composed with :func:`model.compose`, signals named as in :mod:`model.subsystems`)::

    DC link --Vterm--> inverter (model.plant.inverter) --Va--> drivetrain (model.subsystems.drivetrain)
       ^                  |  Va = duty Vterm, idc = duty ia, duty = clip(duty_cmd, -1, 1)
       +-------idc--------+

with the DC link either the paper's battery (:func:`model.subsystems.battery`, ``"unified"``: the DC
link is the battery's terminal voltage and the battery carries ``idc``) or an ideal source
(:func:`model.subsystems.source`, ``"drivetrain_only"``: ``Vterm = Voc``, the setting of
:func:`model.drivetrain_only`); for the element split of claim 6.4.5-d also the source with only the
series resistance (``"drivetrain_with_Rs"``: ``Vterm = Voc - Rs idc``, :data:`ELEMENT_PLANTS`).  The armature voltage is the controlled input, through the inverter's
voltage limit ``|Va| <= Vterm`` (``|duty| <= 1``).

The controller is two subsystems:

modulator (the duty rule: how the voltage command becomes a duty cycle; :data:`DUTY_RULES`)
    inputs ``Va_cmd`` [V], ``Vdc`` [V] (the measured DC-link voltage, ``Vterm``); outputs
    ``duty_cmd`` [1] and ``Va_lim`` [V], the voltage the controller believes it applies,
    ``clip(duty_cmd, -1, 1) x divisor`` (the anti-windup's tracking signal).

    ``"nominal"``  ``duty_cmd = Va_cmd / V_nominal`` with ``V_nominal`` = the battery's ``Voc``
                   (no measurement): the applied ``Va = Va_cmd Vterm / V_nominal``, so every sag of
                   the terminal voltage (``Rs``, the RC pair) changes the loop gain and enters the loop;
    ``"measured"`` DC-link feed-forward ``duty_cmd = Va_cmd / Vf``, with ``Vf`` the measured ``Vterm``
                   through a first-order sensor filter ``tau_f dVf/dt = Vterm - Vf`` (state ``Vf``;
                   ``tau_f`` = ``dc_filter_tau_s``, default 0.2 ms, ten times faster than the current
                   loop).  Below ``1/tau_f`` the applied ``Va = Va_cmd`` whatever the battery does, so
                   the drive draws constant power from it; the filter also breaks the algebraic loop
                   ``duty -> idc -> Vterm -> duty``.
    On the ideal DC link the two rules coincide (``Vterm = Voc = V_nominal``).

controller (``Va_cmd`` from ``wm_ref``, the measured ``wm``, ``ia``, and ``Va_lim`` for anti-windup)
    a) :func:`cascade_pi` (states ``xi_w``, ``xi_i``): speed PI ``i_ref = Kp_w e_w + xi_w``,
       ``e_w = wm_ref - wm``; current PI with back-EMF feed-forward
       ``Va_cmd = Kp_i (i_ref - ia) + xi_i + Kff wm``.  Back-calculation anti-windup (switchable):
       ``dxi_i/dt = Ki_i e_i + (Va_lim - Va_cmd)/Tt_i`` and, so that the speed loop stops integrating
       while the *voltage* limit holds the current back (there is no separate current limit),
       ``dxi_w/dt = Ki_w e_w + (Va_lim - Va_cmd)/(Kp_i Tt_w)`` (the voltage deficit referred to the
       current it costs through the current PI's proportional gain).  ``Tt = 1/wc`` of each loop.
    b) :func:`lqr_controller` (state ``xi``, the integral of ``wm_ref - wm``): state feedback
       ``Va_cmd = -K_x x + K_wm wm_ref + kI xi`` on the design model's states (``ia``, ``wm``, and on
       the unified design also ``Vc`` and, with the measured rule, ``Vf``); back-calculation
       ``dxi/dt = e_w + (Va_lim - Va_cmd)/(kI Tt)``, ``Tt = 1/wc_w`` of the PI rule.

Design rules, each applied to the *design model* (:func:`design_model`: the plant of the model a
design is "designed on", with its modulator, linearised at the operating point, input ``Va_cmd``;
for the drivetrain-only model this is exactly :func:`model.drivetrain_only`, ``Va = Va_cmd``):

a) cascaded PI (:func:`design_pi`), the rule of :func:`model.plant.tuning` generalised to the design
   model's local armature dynamics ``dia/dt = a_ii ia + a_iw wm + b_i Va_cmd (+ battery states)``:
   the current PI cancels the armature pole, ``Kp_i = wc_i / b_i``, ``Ki_i = -a_ii wc_i / b_i``
   (drivetrain-only: ``La wc_i``, ``Ra wc_i``), the back-EMF feed-forward ``Kff = -a_iw / b_i``
   (drivetrain-only: ``Kv``), so the closed current loop is ``wc_i / (s + wc_i)``.  The speed loop
   sees ``k_m / s`` with ``k_m = dwm/dt per A`` (``Kt / Jeq``): ``Kp_w = wc_w / k_m``,
   ``Ki_w = wc_w^2 / (4 k_m)`` (a double real pole at ``-wc_w/2`` for an instantaneous current
   loop); bandwidth separation ``wc_i = current_bandwidth_factor Ra/La`` (default 10: 500 rad/s),
   ``wc_w = wc_i / speed_separation`` (default 50: 10 rad/s), as :func:`model.plant.tuning`.  On
   the drivetrain-only model the closed-loop poles are then exactly ``-Ra/La`` (cancelled) and the
   roots of ``s (s + wc_i)(J s + Beq) + wc_i Kt (Kp_w s + Ki_w) = 0`` (``tests/test_control.py``).
b) LQR with integral action (:func:`design_lqr`): ``control.lqr`` on the design model without SOC
   (an integrator that feeds nothing back: not stabilisable by any weight worth paying, and not
   a speed-control concern) augmented by ``dxi/dt = wm_ref - wm``; Bryson's rule:
   ``Q = diag(1/ia_max^2, 1/wm_max^2, 1/xi_max^2)`` on ``ia``, ``wm``, ``xi`` (battery and filter
   states unweighted), ``R = 1/Va_max^2``, with the defaults ``ia_max = 100 A``,
   ``wm_max = 1 rad/s``, ``xi_max = 0.1 rad``, ``Va_max = 50 V``
   (:data:`LQR_WEIGHTS`).  A state the evaluated plant does not have (``Vc`` of a unified design on
   the ideal DC link) is not fed back: its deviation is zero there.

Operating point (:func:`operating_point`): ``wm = wm_ref``, ``ia = (Beq wm + T_load)/Kt``,
``Va = Ra ia + Kv wm``; the battery at its steady state under ``idc = duty ia`` (RC pair charged,
``duty`` the smaller root of ``(Rs + Rth) ia duty^2 - Voc duty + Va = 0``), SOC held at the
configured initial SOC (it has no equilibrium under load; it feeds nothing back).

Analysis (:func:`analyse`): closed-loop poles of the linearisation (:func:`model.linearize`,
complex step, exact) at the equilibrium; loop transfer function at the *plant input* (the duty
cycle: the loop is cut between the modulator's ``duty_cmd`` and the inverter, ``L = -G`` with ``G``
from the inverter's duty to the modulator's ``duty_cmd``), with the states it cannot see removed
exactly (:func:`model.frequency.minimal_channel`: SOC, whose pole at the origin would otherwise
sit, cancelled, in ``L``); gain, phase and delay margins by ``control.stability_margins``
(``returnall``: the smallest of each; delay margin = min over gain crossovers of ``PM / w_gc``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import control as ct
import numpy as np

from ..core.compose import compose
from ..analysis.frequency import dc_gain, minimal_channel
# the margins of a loop realisation: model/margins.py (re-exported: the control study's API)
from ..analysis.margins import closes_stable, frequency_grid, loop_response, margins, margins_sweep
from ..analysis.modes import participation_factors
from ..core.parameters import Parameters
from ..vehicle.plant import clip, inverter, tuning
from ..core.simulate import Simulation, linearize, simulate, time_grid
from ..core.simulate import equilibrium as solve_equilibrium
from ..core.system import System, linear, nonlinear
from ..core.subsystems import battery, drivetrain, source

__all__ = ["DUTY_RULES", "PLANTS", "ELEMENT_PLANTS", "DESIGNS", "LQR_WEIGHTS", "Design", "OperatingPoint", "operating_point",
           "modulator", "cascade_pi", "lqr_controller", "plant_parts", "closed_loop", "design_model", "design_pi",
           "design_lqr", "design", "equilibrium", "loop_transfer", "margins", "margins_sweep", "closes_stable", "frequency_grid", "closed_loop_poles",
           "analyse", "Analysis", "EQUILIBRIUM_TOL", "DEFAULTS", "with_defaults", "linear_step", "recovery_time", "rejection_metrics",
           "load_pulse", "saturation_metrics", "margin_comparison", "loop_response", "RECOVERY_BAND"]

DUTY_RULES = ("nominal", "measured")
PLANTS = ("drivetrain_only", "unified")
#: the plants of the element split (claim 6.4.5-d): :data:`PLANTS` with, between them, the DC link with only the
#: battery's series resistance (``model.subsystems.source(include_Rs=True)``: ``Vterm = Voc - Rs idc``, no state;
#: named as in ``tables/drivetrain_comparison.csv``). Removing the RC pair alone is ``unified`` ->
#: ``drivetrain_with_Rs``; removing ``Rs`` then is ``drivetrain_with_Rs`` -> ``drivetrain_only``.
ELEMENT_PLANTS = ("drivetrain_only", "drivetrain_with_Rs", "unified")
DESIGNS = ("pi", "lqr")
#: Bryson's-rule limits of the LQR weights: ia_max [A], wm_max [rad/s], xi_max [rad], Va_max [V]
LQR_WEIGHTS = {"ia_max_A": 100.0, "wm_max_rad_s": 1.0, "xi_max_rad": 0.1, "Va_max_V": 50.0}
#: default DC-link sensor filter time constant of the "measured" duty rule [s]
DC_FILTER_TAU = 2e-4

OUTPUTS = {"wm": "drivetrain.wm", "ia": "drivetrain.ia", "Te": "drivetrain.Te", "Va": "inverter.Va",
           "duty": "inverter.duty", "iL": "inverter.idc", "Vterm": "dc.Vterm", "Va_cmd": "controller.Va_cmd",
           "Va_lim": "modulator.Va_lim", "duty_cmd": "modulator.duty_cmd"}


def _check(name, value, allowed):
    if value not in allowed:
        raise ValueError(f"{name} = {value!r}: must be one of {list(allowed)}")


# ---------------------------------------------------------------------------- operating point
@dataclass(frozen=True)
class OperatingPoint:
    """The steady state of the plant at ``wm = wm_ref`` under ``T_load`` (module docstring)."""

    plant: str
    wm: float
    T_load: float
    Voc: float
    ia: float
    Va: float
    duty: float
    Vterm: float
    Vc: float
    SOC: float


def operating_point(p: Parameters, plant: str, wm: float, T_load: float, formulation: str = "thevenin") -> OperatingPoint:
    """The plant's steady state at speed ``wm`` [rad/s] under ``T_load`` [N m] (module docstring)."""
    _check("plant", plant, ELEMENT_PLANTS)
    d, b = p.drivetrain, p.battery
    ia = (d.Beq * wm + T_load) / d.Kt
    Va = d.Ra * ia + d.Kv * wm
    R = {"unified": b.Rs + b.Rth, "drivetrain_with_Rs": b.Rs}.get(plant, 0.0)
    disc = b.Voc ** 2 - 4 * R * ia * Va
    if disc < 0:
        raise ValueError(f"no operating point at wm = {wm} rad/s, T_load = {T_load} N m: the battery cannot deliver "
                         f"Va ia = {Va * ia:.4g} W (maximum Voc^2/(4 (Rs + Rth)) = {b.Voc ** 2 / (4 * R):.4g} W)")
    duty = Va / b.Voc if R * ia == 0 else (b.Voc - math.sqrt(disc)) / (2 * R * ia)
    if abs(duty) > 1:
        raise ValueError(f"no operating point at wm = {wm} rad/s, T_load = {T_load} N m: it needs duty {duty:.4g}, "
                         "beyond the inverter's limit |duty| <= 1")
    idc = duty * ia
    Vterm = b.Voc - R * idc
    if plant == "unified":
        Vc = b.Rth * idc if formulation == "thevenin" else b.Voc - b.Rth * idc
    else:
        Vc = float("nan")
    return OperatingPoint(plant, float(wm), float(T_load), float(b.Voc), float(ia), float(Va), float(duty),
                          float(Vterm), float(Vc), float(p.initial_state.SOC))


# ---------------------------------------------------------------------------- subsystems
def modulator(rule: str, V_nominal: float, tau_f: float = DC_FILTER_TAU) -> System:
    """The duty rule (module docstring): inputs ``Va_cmd``, ``Vdc``; outputs ``duty_cmd``, ``Va_lim``
    (and ``Vf`` for ``"measured"``, whose state it is)."""
    _check("duty rule", rule, DUTY_RULES)
    if rule == "nominal":
        def out(t, x, u):
            d = u[0] / V_nominal
            return np.array([d, clip(d, -1.0, 1.0) * V_nominal])

        return nonlinear(None, out, inputs=["Va_cmd", "Vdc"], outputs=["duty_cmd", "Va_lim"], name="modulator",
                         feedthrough={"duty_cmd": ["Va_cmd"], "Va_lim": ["Va_cmd"]})

    def rhs(t, x, u):
        return np.array([(u[1] - x[0]) / tau_f])

    def out_m(t, x, u):
        d = u[0] / x[0]
        return np.array([d, clip(d, -1.0, 1.0) * x[0], x[0]])

    return nonlinear(rhs, out_m, states=["Vf"], inputs=["Va_cmd", "Vdc"], outputs=["duty_cmd", "Va_lim", "Vf"],
                     name="modulator", feedthrough={"duty_cmd": ["Va_cmd"], "Va_lim": ["Va_cmd"]})


def cascade_pi(g: dict, anti_windup: bool = True) -> System:
    """The cascaded speed and current PI with back-calculation anti-windup (module docstring, a);
    gains ``g`` from :func:`design_pi`."""
    aw = 1.0 if anti_windup else 0.0
    Kp_w, Ki_w, Kp_i, Ki_i, Kff = g["Kp_w"], g["Ki_w"], g["Kp_i"], g["Ki_i"], g["Kff"]
    Tt_w, Tt_i = g["Tt_w"], g["Tt_i"]

    def law(x, u):
        e_w = u[0] - u[1]
        i_ref = Kp_w * e_w + x[0]
        e_i = i_ref - u[2]
        return e_w, i_ref, e_i, Kp_i * e_i + x[1] + Kff * u[1]

    def rhs(t, x, u):
        e_w, i_ref, e_i, Va_cmd = law(x, u)
        deficit = aw * (u[3] - Va_cmd)
        return np.array([Ki_w * e_w + deficit / (Kp_i * Tt_w), Ki_i * e_i + deficit / Tt_i])

    def out(t, x, u):
        e_w, i_ref, e_i, Va_cmd = law(x, u)
        return np.array([Va_cmd, i_ref])

    # the limited voltage feeds the integrators only (anti-windup): no algebraic loop through the modulator
    return nonlinear(rhs, out, states=["xi_w", "xi_i"], inputs=["wm_ref", "wm", "ia", "Va_lim"],
                     outputs=["Va_cmd", "i_ref"], name="controller",
                     feedthrough={"Va_cmd": ["wm_ref", "wm", "ia"], "i_ref": ["wm_ref", "wm"]})


def lqr_controller(K: dict, kI: float, K_ref: float, Tt: float, anti_windup: bool = True) -> System:
    """State feedback with integral action (module docstring, b): ``K`` = ``{state: gain}`` of the
    states fed back (inputs of the same names), ``kI`` the integral gain, ``K_ref`` the reference gain."""
    aw = 1.0 if anti_windup else 0.0
    names = list(K)
    gains = np.array([K[n] for n in names])

    def law(x, u):
        return -(gains @ u[2:2 + len(names)]) + K_ref * u[0] + kI * x[0]

    def rhs(t, x, u):
        return np.array([u[0] - u[1] + aw * (u[-1] - law(x, u)) / (kI * Tt)])

    def out(t, x, u):
        return np.array([law(x, u)])

    inputs = ["wm_ref", "wm_meas"] + names + ["Va_lim"]
    return nonlinear(rhs, out, states=["xi"], inputs=inputs, outputs=["Va_cmd"], name="controller",
                     feedthrough={"Va_cmd": inputs[:-1]})


def plant_parts(p: Parameters, plant: str, formulation: str = "thevenin") -> list:
    """``[dc, inverter, drivetrain]``: the DC link (``battery`` or the ideal ``source``, both named
    ``dc``), :func:`model.plant.inverter` and :func:`model.subsystems.drivetrain`."""
    _check("plant", plant, ELEMENT_PLANTS)
    src = battery(p, formulation) if plant == "unified" else source(p, include_Rs=plant == "drivetrain_with_Rs")
    dc = linear(src.A, src.B, src.C, src.D, states=src.state_labels, inputs=src.input_labels,
                outputs=src.output_labels, name="dc", physics=src.physics)
    return [dc, inverter(), drivetrain(p)]


PLANT_CONNECTIONS = [("inverter.Vdc", "dc.Vterm"), ("dc.iL", "inverter.idc"), ("inverter.ia", "drivetrain.ia"),
                     ("drivetrain.Va", "inverter.Va")]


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


def _modulated_plant(p, plant, rule, formulation, tau_f):
    parts = plant_parts(p, plant, formulation) + [modulator(rule, p.battery.Voc, tau_f)]
    conns = PLANT_CONNECTIONS + [("inverter.duty_cmd", "modulator.duty_cmd"), ("modulator.Vdc", "dc.Vterm")]
    outputs = {"ia": "drivetrain.ia", "wm": "drivetrain.wm", "Vterm": "dc.Vterm"}
    return compose(parts, conns, {"Voc": "dc.Voc", "T_load": "drivetrain.T_load", "Va_cmd": "modulator.Va_cmd"},
                   outputs, name=f"{plant}_{rule}")


def _plant_state(sys, op: OperatingPoint, rule: str) -> np.ndarray:
    vals = {"ia": op.ia, "wm": op.wm, "Vc": op.Vc, "SOC": op.SOC, "Vf": op.Vterm}
    return np.array([vals[n] for n in sys.state_labels])


def _va_cmd(op: OperatingPoint, rule: str, V_nominal: float) -> float:
    return op.duty * (V_nominal if rule == "nominal" else op.Vterm)


def design_model(p: Parameters, plant: str, rule: str, wm: float, T_load: float, formulation: str = "thevenin",
                 tau_f: float = DC_FILTER_TAU) -> tuple[System, OperatingPoint]:
    """The design model (module docstring): the plant with its modulator linearised at the operating
    point; inputs ``Voc, T_load, Va_cmd``, outputs ``ia, wm, Vterm``; with the operating point."""
    op = operating_point(p, plant, wm, T_load, formulation)
    sys = _modulated_plant(p, plant, rule, formulation, tau_f)
    x0 = _plant_state(sys, op, rule)
    u0 = np.array([op.Voc, T_load, _va_cmd(op, rule, p.battery.Voc)])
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
    _check("design", kind, DESIGNS)
    s = settings or {}
    tau_f = s.get("dc_filter_tau_s", DC_FILTER_TAU)
    factor = s.get("current_bandwidth_factor", DEFAULTS["current_bandwidth_factor"])
    separation = s.get("speed_separation", DEFAULTS["speed_separation"])
    if kind == "pi":
        return design_pi(p, designed_on, rule, wm, T_load, formulation, factor, separation, tau_f)
    Tt = 1.0 / tuning(p.drivetrain.La, p.drivetrain.Ra, p.drivetrain.Jeq, factor, separation)["wc_w"]
    return design_lqr(p, designed_on, rule, wm, T_load, formulation, s.get("lqr"), tau_f, Tt)


# ---------------------------------------------------------------------------- closed loop
def closed_loop(p: Parameters, d: Design, plant: str, anti_windup: bool = True, break_loop: bool = False):
    """The controller ``d`` on ``plant`` (:data:`ELEMENT_PLANTS`), composed by :func:`model.compose`: inputs
    ``Voc, T_load, wm_ref`` (``break_loop``: also ``duty``, the inverter's duty command, the
    modulator's ``duty_cmd`` then only an output), outputs ``wm, ia, Te, Va, duty, iL, Vterm, Va_cmd,
    Va_lim, duty_cmd`` (and ``Vc``, ``SOC`` on the unified plant, ``i_ref`` for the PI, ``Vf`` for the
    measured rule)."""
    parts = plant_parts(p, plant, d.formulation) + [modulator(d.rule, d.V_nominal, d.tau_f)]
    conns = list(PLANT_CONNECTIONS) + [("modulator.Vdc", "dc.Vterm"), ("controller.Va_lim", "modulator.Va_lim"),
                                       ("modulator.Va_cmd", "controller.Va_cmd"), ("controller.wm", "drivetrain.wm")]
    outputs = dict(OUTPUTS)
    if d.kind == "pi":
        ctrl = cascade_pi(d.gains, anti_windup)
        conns += [("controller.ia", "drivetrain.ia")]
        outputs["i_ref"] = "controller.i_ref"
    else:
        available = {"ia": "drivetrain.ia", "wm": "drivetrain.wm"}
        if plant == "unified":
            available["Vc"] = "dc.Vc"
        if d.rule == "measured":
            available["Vf"] = "modulator.Vf"
        K = {n: k for n, k in d.gains["K"].items() if n in available}
        ctrl = lqr_controller(K, d.gains["kI"], d.gains["K_ref"], d.gains["Tt"], anti_windup)
        conns = [c for c in conns if c[0] != "controller.wm"] + [("controller.wm_meas", "drivetrain.wm")]
        conns += [(f"controller.{n}", available[n]) for n in K]
    parts.append(ctrl)
    if plant == "unified":
        outputs.update({"Vc": "dc.Vc", "SOC": "dc.SOC"})
    if d.rule == "measured":
        outputs["Vf"] = "modulator.Vf"
    inputs = {"Voc": "dc.Voc", "T_load": "drivetrain.T_load", "wm_ref": "controller.wm_ref"}
    if break_loop:
        inputs["duty"] = "inverter.duty_cmd"
    else:
        conns.append(("inverter.duty_cmd", "modulator.duty_cmd"))
    return compose(parts, conns, inputs, outputs, name=f"{d.kind}_{d.designed_on}_on_{plant}_{d.rule}",
                   info={"design": d, "plant": plant, "feedback": K if d.kind == "lqr" else None})


def equilibrium(p: Parameters, sys, wm_ref: float, T_load: float) -> tuple[np.ndarray, np.ndarray]:
    """``(x, u)`` of the closed loop ``sys`` (:func:`closed_loop`) at rest at ``wm = wm_ref`` under
    ``T_load``: the plant at its :func:`operating_point`, the controller's integrators where they hold
    it there, refined by :func:`model.simulate.equilibrium` (Newton, scaled, on every state but SOC,
    which stays at the initial SOC).  Raises ``ValueError`` when the result is not at rest to
    :data:`EQUILIBRIUM_TOL`."""
    d, plant = sys.info["design"], sys.info["plant"]
    op = operating_point(p, plant, wm_ref, T_load, d.formulation)
    Va_cmd = _va_cmd(op, d.rule, d.V_nominal)
    vals = {"ia": op.ia, "wm": op.wm, "Vc": op.Vc, "SOC": op.SOC, "Vf": op.Vterm}
    if d.kind == "pi":
        g = d.gains
        vals.update(xi_w=op.ia, xi_i=Va_cmd - g["Kff"] * op.wm)
    else:
        fb = sum(k * vals[n] for n, k in sys.info["feedback"].items())
        vals["xi"] = (Va_cmd + fb - d.gains["K_ref"] * wm_ref) / d.gains["kI"]
    names = list(sys.state_labels)
    x = np.array([vals[n] for n in names], float)
    u = np.array([p.battery.Voc, T_load, wm_ref] + ([op.duty] if "duty" in sys.input_labels else []))
    x, _ = solve_equilibrium(sys, u, unknowns=[n for n in names if n != "SOC"], x_guess=x, scaled=True, xtol=1e-14,
                             rest_tol=EQUILIBRIUM_TOL, at=f"at wm_ref = {wm_ref} rad/s, T_load = {T_load} N m")
    return x, u


#: the largest ``|dx/dt| / max(|x|, 1)`` [1/s] (SOC excepted) :func:`equilibrium` accepts as at rest
EQUILIBRIUM_TOL = 1e-8


def closed_loop_poles(p: Parameters, sys, wm_ref: float, T_load: float) -> tuple[np.ndarray, System]:
    """Eigenvalues of the closed loop linearised at its equilibrium, and the linearisation."""
    x, u = equilibrium(p, sys, wm_ref, T_load)
    lin = linearize(sys, x, u)
    return np.linalg.eigvals(np.asarray(lin.A)), lin


def loop_transfer(p: Parameters, d: Design, plant: str, wm_ref: float, T_load: float):
    """The loop transfer function at the plant input, ``L = -G`` (module docstring), as a minimal
    ``(A, b, c, d)`` realisation (:func:`model.frequency.minimal_channel`: SOC removed)."""
    sys = (closed_loop(p, d, plant, break_loop=True))
    x, u = equilibrium(p, sys, wm_ref, T_load)
    lin = linearize(sys, x, u)
    A, b, c, dd = minimal_channel(lin, "duty", "duty_cmd")
    return A, b, -c, -dd


@dataclass(frozen=True)
class Analysis:
    """Closed-loop poles, margins and the linearised closed loop of a design on a plant."""

    design: Design
    plant: str
    poles: np.ndarray
    margins: dict
    linear: System
    x0: np.ndarray
    u0: np.ndarray
    y0: np.ndarray
    loop: tuple

    @property
    def dynamic_poles(self) -> np.ndarray:
        """The poles without the SOC integrator's (exactly 0 in the linearisation)."""
        return self.poles[np.abs(self.poles) > 1e-9]

    @property
    def battery_share(self) -> np.ndarray:
        """Per pole (of :attr:`poles`), the participation of the battery states ``Vc`` and ``SOC``
        (:func:`model.modes.participation_factors` summed over them; 0 on the ideal DC link)."""
        lam, P = participation_factors(np.asarray(self.linear.A))
        order = [int(np.argmin(np.abs(lam - p_))) for p_ in self.poles]
        rows = [j for j, n in enumerate(self.linear.state_labels) if n in ("Vc", "SOC")]
        return P[rows][:, order].sum(axis=0) if rows else np.zeros(self.poles.size)

    @property
    def drive_poles(self) -> np.ndarray:
        """The dynamic poles the drive's states dominate (battery participation below one half): the
        RC pair's own pole (``-1/(Rth Cth)``, barely moved by any controller) is not one of them."""
        keep = (np.abs(self.poles) > 1e-9) & (self.battery_share < 0.5)
        return self.poles[keep]

    @property
    def stable(self) -> bool:
        return bool(np.all(self.dynamic_poles.real < 0))

    @property
    def slowest_decay(self) -> float:
        return float(np.min(-self.dynamic_poles.real))

    @property
    def slowest_drive_decay(self) -> float:
        return float(np.min(-self.drive_poles.real))

    @property
    def min_damping(self) -> float:
        return float(np.min(-self.dynamic_poles.real / np.abs(self.dynamic_poles)))

    @property
    def speed_error_per_load(self) -> float:
        """The closed loop's DC gain ``T_load -> wm`` [rad/s per N m] (SOC removed,
        :func:`model.frequency.dc_gain`): 0 with integral action (zero steady-state speed error)."""
        return dc_gain(self.linear, "T_load", "wm")


def analyse(p: Parameters, d: Design, plant: str, wm_ref: float, T_load: float) -> Analysis:
    """Poles and margins of design ``d`` on ``plant`` at ``(wm_ref, T_load)`` (the closed loop
    linearised, :func:`model.simulate.linearize`)."""
    sys = closed_loop(p, d, plant)
    x, u = equilibrium(p, sys, wm_ref, T_load)
    lin = linearize(sys, x, u)
    poles = np.linalg.eigvals(np.asarray(lin.A))
    L = loop_transfer(p, d, plant, wm_ref, T_load)
    y0 = np.asarray(sys.output(0.0, x, u), float)
    return Analysis(d, plant, poles, margins(L), lin, x, u, y0, L)


# ---------------------------------------------------------------------------- scenarios and metrics
#: The control study's settings' defaults (config ``studies.control``): the one copy.  The model is the
#: source and ``config/schema.yaml`` reads them from here (its ``studies.control`` node says
#: ``x-defaults-from: model.control.DEFAULTS``; :func:`studies.settings.load_schema` fills them in and
#: refuses a key either side lacks), not the other way round: ``model/`` does no file I/O and must work
#: installed without the repository's ``config/`` (callers without a config, :func:`with_defaults`,
#: :func:`design`, get them from here), while the pipeline always has the model.
DEFAULTS = {
    "formulation": "thevenin", "wm_ref_rad_s": 300.0, "T_load_Nm": 50.0, "T_load_step_Nm": 50.0, "t_step_s": 0.1,
    "horizon_s": 2.0, "dt_s": 0.001, "current_bandwidth_factor": 10.0, "speed_separation": 50.0,
    "dc_filter_tau_s": DC_FILTER_TAU, "lqr": dict(LQR_WEIGHTS),
    "saturation": {"wm_ref_rad_s": 370.0, "T_load_Nm": 800.0, "t_release_s": 1.1, "horizon_s": 4.0, "dt_s": 0.002,
                   "rtol": 1e-6},
}


def with_defaults(s: dict | None) -> dict:
    """``s`` merged over :data:`DEFAULTS` (one level deep for ``lqr`` and ``saturation``)."""
    s = dict(s or {})
    out = {**DEFAULTS, **s}
    for k in ("lqr", "saturation"):
        out[k] = {**DEFAULTS[k], **(s.get(k) or {})}
    return out


def linear_step(a: Analysis, dT: float, t_step: float, horizon: float, dt: float) -> Simulation:
    """The load step ``T_load -> T_load + dT`` at ``t_step`` on the linearised closed loop of ``a``
    (exact zero-order hold, :func:`model.simulate`), returned in absolute values (equilibrium plus
    deviation) with the closed loop's signal names; its ``system`` is the linearised closed loop
    (``meta["deviation"] = False``: :meth:`model.simulate.Simulation.signal` adds the operating
    point's values to a qualified signal's deviation)."""
    lin = a.linear
    t = time_grid(horizon, dt, [t_step])
    du = np.zeros((t.size, lin.ninputs))
    du[t >= t_step, list(lin.input_labels).index("T_load")] = dT
    n = lin.nstates
    states_only = ct.ss(lin.A, lin.B, np.eye(n), np.zeros((n, lin.ninputs)))   # the states, then y = C x + D u
    x = simulate(states_only, t, du, np.zeros(n)).x
    y = x @ np.asarray(lin.C).T + du @ np.asarray(lin.D).T
    return Simulation(t=t, u=du + a.u0, x=x + a.x0, y=y + a.y0, inputs=tuple(lin.input_labels),
                      states=tuple(lin.state_labels), outputs=tuple(lin.output_labels),
                      meta={"linear": True, "deviation": False}, system=lin)


def recovery_time(t: np.ndarray, wm: np.ndarray, wm_ref: float, t_event: float, band: float) -> float:
    """Time after ``t_event`` from which ``|wm - wm_ref| <= band`` holds to the end (0 if it never
    leaves the band; ``nan`` if it is outside at the end of the horizon)."""
    after = t >= t_event
    out = np.nonzero(after & (np.abs(wm - wm_ref) > band))[0]
    if out.size == 0:
        return 0.0
    if out[-1] == t.size - 1:
        return math.nan
    return float(t[out[-1] + 1] - t_event)


#: the recovery band: this share of the run's peak speed deviation
RECOVERY_BAND = 0.02


def rejection_metrics(sim: Simulation, wm_ref: float, t_step: float) -> dict:
    """Load-step rejection: ``speed_dip_rad_s`` (``wm_ref - min wm`` after the step),
    ``recovery_time_2pct_s`` (:func:`recovery_time` with the band 2 % of that dip),
    ``peak_current_A`` (max ``ia`` after the step), ``vterm_sag_V`` (``Vterm`` before the step minus
    its minimum after it; 0 on the ideal DC link), ``max_duty`` (max ``|duty|``)."""
    t = sim.t
    after = t >= t_step
    k0 = int(np.searchsorted(t, t_step)) - 1
    wm = sim["wm"]
    dip = float(wm_ref - wm[after].min())
    vt = sim["Vterm"]
    rec = recovery_time(t, wm, wm_ref, t_step, RECOVERY_BAND * abs(dip))
    return {"speed_dip_rad_s": dip, "recovered": bool(np.isfinite(rec)), "recovery_time_2pct_s": rec,
            "peak_current_A": float(sim["ia"][after].max()),
            "vterm_sag_V": float(vt[k0] - vt[after].min()),
            "max_duty": float(np.max(np.abs(sim["duty"])))}


def load_pulse(p: Parameters, d: Design, plant: str, wm_ref: float, T_before: float, T_pulse: float, t_step: float,
               t_release: float, horizon: float, dt: float, anti_windup: bool = True, rtol: float = 1e-7) -> Simulation:
    """The nonlinear closed loop (:func:`closed_loop`, the inverter's limit acting) under a load
    pulse ``T_before -> T_pulse`` at ``t_step``, back at ``t_release``, from the equilibrium at
    ``(wm_ref, T_before)``; stiff integration (:func:`model.simulate`, ``rtol``, ``atol`` 1e-6)."""
    sys = closed_loop(p, d, plant, anti_windup=anti_windup)
    x0, u0 = equilibrium(p, sys, wm_ref, T_before)
    t = time_grid(horizon, dt, [t_step, t_release])
    u = np.tile(u0, (t.size, 1))
    u[(t >= t_step) & (t < t_release), 1] = T_pulse
    return simulate(sys, t, u, x0, meta={"anti_windup": anti_windup}, rtol=rtol, atol=1e-6)


def saturation_metrics(sim: Simulation, wm_ref: float, t_step: float, t_release: float) -> dict:
    """Of a :func:`load_pulse` run: ``speed_dip_rad_s`` (during the pulse), ``overshoot_rad_s``
    (``max wm - wm_ref`` after the release), ``recovery_time_2pct_s`` (after the release, band 2 % of
    the dip), ``time_at_voltage_limit_s`` (samples with ``|duty_cmd| >= 1``, times ``dt``),
    ``max_va_over_vterm`` (max ``|Va| / Vterm``: <= 1, the limit respected), ``peak_current_A``."""
    t = sim.t
    wm = sim["wm"]
    during = (t >= t_step) & (t < t_release)
    after = t >= t_release
    dip = float(wm_ref - wm[during].min())
    dt = np.diff(t, append=t[-1])
    rec = recovery_time(t, wm, wm_ref, t_release, RECOVERY_BAND * abs(dip))
    return {"speed_dip_rad_s": dip, "overshoot_rad_s": float(max(wm[after].max() - wm_ref, 0.0)),
            "recovered": bool(np.isfinite(rec)), "recovery_time_2pct_s": rec,
            "time_at_voltage_limit_s": float(np.sum(dt[np.abs(sim["duty_cmd"]) >= 1.0])),
            "max_va_over_vterm": float(np.max(np.abs(sim["Va"]) / sim["Vterm"])),
            "peak_current_A": float(sim["ia"].max())}


def margin_comparison(p: Parameters, s: dict | None = None, kind: str = "pi", plants: tuple = PLANTS) -> dict:
    """The margins (:func:`margins`) of a ``kind`` controller designed on the drivetrain-only model,
    evaluated on each of ``plants`` (default the drivetrain-only and the unified model;
    :data:`ELEMENT_PLANTS` adds the drivetrain with ``Rs`` only), per duty rule, at the settings'
    operating point: ``{(rule, plant): margins}`` plus ``{("stable", rule, plant): bool}``."""
    for plant in plants:
        _check("plant", plant, ELEMENT_PLANTS)
    s = with_defaults(s)
    w0, T0 = s["wm_ref_rad_s"], s["T_load_Nm"]
    out = {}
    for rule in DUTY_RULES:
        d = design(kind, p, "drivetrain_only", rule, w0, T0, s["formulation"], s)
        for plant in plants:
            A, b, c, dd = L = loop_transfer(p, d, plant, w0, T0)
            out[(rule, plant)] = margins(L)
            # closing the loop at the cut gives the closed-loop poles L can see (all but SOC and, on the ideal
            # DC link, the undriven sensor filter; tests/test_control.py): stable when all are in the left half-plane
            out[("stable", rule, plant)] = closes_stable(L)
    return out
