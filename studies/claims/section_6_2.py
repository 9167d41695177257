"""Claims audit, Section 6.2 (the load-step response): 6.2-a to 6.2-f.

The current rising to meet the torque demand, the "lightly underdamped" current, the capacitor
voltage's "immediate drop ... followed by a slower decay" (one row per formulation, judged on the
internal node voltage, :func:`model.core.statespace.node_voltage`), the speed dropping and settling
(:func:`model.analysis.modes.modal_split` of the drop), the quasi-constant SOC.
"""

from __future__ import annotations

import math

import numpy as np

import model
from model.analysis.modes import modal_split
from model.core.statespace import node_voltage

from .shared import (CONTRADICTED, IMMEDIATE_SHARE, IMMEDIATE_WINDOW_S, NODE_TEXT, PARTLY, REPRODUCED,
                     SCALE_SEPARATION, SLOW_SHARE, SOC_QUASI_CONSTANT, VISIBLE_OVERSHOOT_PCT, Claim, Context, at,
                     b_entry, g, poles_str)

SECTION = "6.2"


def settling_verdict(slope: float, max_dynamic_real: float, drop: float) -> str:
    """Verdict of 6.2-e from the change of ``dwm/dt`` at the step [rad/s^2], the largest real part
    of the dynamic poles [1/s] and ``drop`` = wm at the step minus the post-step equilibrium speed
    [rad/s]: no drop (``slope >= 0``) contradicted; a drop that converges (every dynamic pole
    decays) to a lower speed reproduced; a drop that does not settle to a lower speed partly."""
    if slope >= 0:
        return CONTRADICTED
    if max_dynamic_real < 0 and drop > 0:
        return REPRODUCED
    return PARTLY


def claims(c: Context) -> list[Claim]:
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
    rows.append(Claim(
        "6.2-a", "6.2", "The current exhibits a sharp transient increase to meet the torque demand.",
        "Kt * (ia_final - ia_before) / delta_T_load after the configured load step >= 0.9 (the current "
        "rises to carry the new load torque; 'sharp' is reported as the 90 % rise time, not judged)",
        ratio, 0.9, REPRODUCED if ok else CONTRADICTED, "both",
        f"ia rises from {g(m['initial_current_A'])} A to {g(m['final_current_A'])} A for a "
        f"{g(dT)} N m step (Kt*delta_ia/delta_T = {g(ratio)}); 90 % of the rise after {g(t90)} s."))

    # 6.2-b: lightly underdamped current
    zeta = c.modes.drivetrain_min_damping
    ov = m["overshoot_pct"]
    if ov >= VISIBLE_OVERSHOOT_PCT and zeta < 1:
        v = REPRODUCED
    elif zeta < 1:
        v = PARTLY
    else:
        v = CONTRADICTED
    rows.append(Claim(
        "6.2-b", "6.2", "The current is followed by a lightly underdamped response before settling.",
        f"current overshoot after the load step >= {VISIBLE_OVERSHOOT_PCT} % and min damping ratio of the "
        "drivetrain modes < 1 (reproduced); damping < 1 but overshoot invisible (partly); otherwise contradicted",
        ov, VISIBLE_OVERSHOOT_PCT, v, "both",
        f"overshoot {g(ov)} %, {m['ia_oscillation_count']} oscillation(s) beyond the 2 % band; drivetrain "
        f"poles {poles_str(c.modes.drivetrain_poles)} (min damping {g(zeta)})."))

    # 6.2-c / 6.2-d: capacitor voltage, both formulations, compared like with like: on the internal
    # node voltage (Vc in the paper's formulation, Voc - Vc in the Thevenin one).  It is a capacitor
    # voltage: continuous, it cannot jump.  "Immediate" is judged against the current that causes it:
    # the share of its eventual change (to the equilibrium under the new load) done by the time ia has
    # completed 90 % of its rise.
    t_cur = c.t_step + t90 if np.isfinite(t90) else float(t[-1])
    for f in model.FORMULATIONS:
        simf = c.step(f)
        tf, vn, vt = simf.t, node_voltage(simf["Vc"], simf["Voc"], f), simf["Vterm"]
        vn0, vt0 = at(tf, vn, c.t_step), at(tf, vt, c.t_step)
        eventual = float(node_voltage(c.equilibrium(f, s["T_load_step_Nm"])[0], p.battery.Voc, f)) - vn0
        done = (at(tf, vn, t_cur) - vn0) / eventual if eventual else 0.0
        dvn10 = at(tf, vn, c.t_step + IMMEDIATE_WINDOW_S) - vn0
        dvt10 = at(tf, vt, c.t_step + IMMEDIATE_WINDOW_S) - vt0
        falls = eventual < 0
        state_note = ("" if f == "paper" else
                      f"; the state Vc (RC-pair voltage) itself moves the other way, by {g(-eventual)} V eventually")
        if done >= IMMEDIATE_SHARE:
            v = REPRODUCED if falls else PARTLY
        else:
            v = CONTRADICTED
        rows.append(Claim(
            "6.2-c", "6.2", "The battery capacitor voltage shows an immediate drop due to increased current draw.",
            f"{NODE_TEXT}: share of its eventual change (to the equilibrium under the new load) completed when ia "
            f"has completed 90 % of its rise >= {IMMEDIATE_SHARE} and it falls (reproduced); as fast but it rises "
            "(partly); otherwise contradicted (a capacitor voltage lags the current, it cannot jump)",
            done, IMMEDIATE_SHARE, v, f,
            f"when ia has done 90 % of its rise ({g(t_cur - c.t_step)} s after the step) the node voltage has done "
            f"{g(100 * done)} % of its eventual {g(eventual)} V change; within {IMMEDIATE_WINDOW_S * 1e3:g} ms it "
            f"moves {g(dvn10)} V while the terminal voltage moves {g(dvt10)} V{state_note}."))

        # 6.2-d: followed by a slower decay governed by electrochemical dynamics
        tau_ec = float(c.modes.electrochemical["time_constant_s"])
        rest = 1.0 - done
        slower = tau_ec > 1.0 / c.modes.drivetrain_min_decay
        if rest >= SLOW_SHARE and slower:
            v = REPRODUCED if falls else PARTLY
        else:
            v = CONTRADICTED
        rows.append(Claim(
            "6.2-d", "6.2", "... followed by a slower decay governed by electrochemical dynamics.",
            f"{NODE_TEXT}: share of its eventual change still to come when ia has completed 90 % of its rise >= "
            f"{SLOW_SHARE} and the electrochemical time constant exceeds the slowest drivetrain one, the node voltage "
            "decreasing (reproduced); the same with it increasing (partly); otherwise contradicted",
            rest, SLOW_SHARE, v, f,
            f"{g(100 * rest)} % of the node voltage's {g(eventual)} V change comes after the current has settled, "
            f"with the electrochemical time constant {g(tau_ec)} s (slowest drivetrain "
            f"{g(1.0 / c.modes.drivetrain_min_decay)} s){state_note}."))

    # 6.2-e: speed drops and settles to a new steady state: the post-step equilibrium, reached in two
    # stages (drivetrain modes, then the electrochemical mode), judged independently of the horizon
    wm = sim["wm"]
    x_pre = sim.x[k0]                                       # the state at the step (ia, wm, Vc continuous)
    x_eq = c.equilibrium("paper", s["T_load_step_Nm"])
    j_wm = model.STATES.index("wm")
    u_after = np.array([p.battery.Voc, s["T_load_step_Nm"]])
    slope = b_entry(c.sys["paper"], "wm", "T_load") * dT    # change of dwm/dt at the step [rad/s^2]: -dT/Jeq
    drop_eq = float(x_pre[j_wm] - x_eq[j_wm])
    row_wm = np.eye(len(model.STATES))[j_wm]
    total, slow = modal_split(c.sys["paper"], x_pre, u_after, row_wm, complex(c.modes.electrochemical["real"],
                                                                              c.modes.electrochemical["imag"]))
    slow_share = slow / total if total else 0.0
    dyn_re = float(c.modes.dynamic["real"].max())
    converges = dyn_re < 0
    to_come = (float(wm[-1]) - x_eq[j_wm]) / drop_eq if drop_eq else 0.0
    v = settling_verdict(slope, dyn_re, drop_eq)
    tau_ec = float(c.modes.electrochemical["time_constant_s"])
    tau_dt = 1.0 / c.modes.drivetrain_min_decay
    if not converges:
        how = (f"it does not settle: a dynamic pole at {g(dyn_re)} 1/s grows, so the post-step equilibrium "
               f"({g(x_eq[j_wm])} rad/s, {g(drop_eq)} rad/s below wm at the step) is never approached")
    else:
        stages = (f"in two stages: {g(100 * (1 - slow_share))} % of the drop on the electromechanical time scale "
                  f"(drivetrain modes, slowest time constant {g(tau_dt)} s), {g(100 * slow_share)} % on the "
                  f"electrochemical one (tau {g(tau_ec)} s)" if tau_ec >= SCALE_SEPARATION * tau_dt else
                  f"the electrochemical (tau {g(tau_ec)} s) and drivetrain (slowest {g(tau_dt)} s) time scales are "
                  f"not separated ({g(100 * slow_share)} % of the drop in the electrochemical mode)")
        how = (f"settles {g(drop_eq)} rad/s lower, at {g(x_eq[j_wm])} rad/s (slowest dynamic pole {g(dyn_re)} "
               f"1/s); {stages}")
    rows.append(Claim(
        "6.2-e", "6.2", "The speed instantly drops upon load application and settles to a new steady-state value.",
        "the step makes dwm/dt fall at once (-delta_T/Jeq < 0), every dynamic pole decays (the response converges to "
        "the post-step equilibrium, model.equilibrium) and that equilibrium speed is lower: reproduced; drops but "
        "does not settle to a lower speed: partly; no drop: contradicted; measured: wm at the step minus the "
        "equilibrium speed [rad/s] (independent of the horizon)",
        drop_eq, 0.0, v, "both",
        f"wm starts falling at {g(slope)} rad/s^2 and {how}; at the end of the {g(s['horizon_s'])} s horizon wm = "
        f"{g(float(wm[-1]))} rad/s, {g(100 * to_come)} % of the drop still to come."))

    # 6.2-f: SOC quasi-constant over short horizons
    dsoc = abs(m["soc_change"])
    rows.append(Claim(
        "6.2-f", "6.2", "The SOC evolves on a significantly slower time scale and appears quasi-constant over "
        "short simulation horizons.",
        f"|delta SOC| over the configured step horizon ({g(s['horizon_s'])} s) < {SOC_QUASI_CONSTANT}, and the "
        "SOC mode is the integrator at the origin",
        dsoc, SOC_QUASI_CONSTANT,
        REPRODUCED if dsoc < SOC_QUASI_CONSTANT and c.modes.n_origin == 1 else CONTRADICTED, "both",
        f"SOC changes by {g(m['soc_change'])} over {g(s['horizon_s'])} s (Qnom = {g(p.battery.Qnom)} C); "
        f"{c.modes.n_origin} pole(s) at the origin."))
    return rows

