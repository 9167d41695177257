"""Claims audit, Section 6.4.3 (battery parameters: Cth, Rth, Rs): 6.4.3-a to 6.4.3-e.

Over the configured pole-migration sweeps (validated parameter sets, ``Parameters.replace``):
the electrochemical pole against Cth, the voltage sag against Rth on two horizons (6.4.3-b: the
quasi-static sag between the equilibria, split exactly with :func:`model.analysis.modes.modal_split`;
6.4.3-b2: the sag within the configured transient horizon), the drivetrain-pair damping ratio
(:func:`model.analysis.modes.drivetrain_damping_ratio`) and the current overshoot against Rth and Rs.
"""

from __future__ import annotations

import math

import numpy as np

from model.analysis.modes import REAL_TOL, modal_split
from model.core.statespace import terminal_voltage_row

from .shared import (CONTRADICTED, MONO_TOL, NOT_TESTABLE, OVERSHOOT_TREND_PP, PARTLY, REPRODUCED, SAG_AMPLIFIED,
                     TREND_REL, Claim, Context, g, trend_word)

SECTION = "6.4.3"


def _monotone(y: np.ndarray, direction: int) -> bool:
    """Non-decreasing (+1) or non-increasing (-1) up to a tolerance relative to the range."""
    y = np.asarray(y, float)
    tol = MONO_TOL * max(np.max(np.abs(y)), 1e-300)
    return bool(np.all(direction * np.diff(y) >= -tol))


def _trend(values: np.ndarray, direction: int, rel: bool = True, minimum: float = TREND_REL) -> tuple[bool, float]:
    """(monotone in ``direction`` and moved by at least ``minimum``, signed change first -> last
    in ``direction``, relative to the first value if ``rel``)."""
    y = np.asarray(values, float)
    change = direction * (y[-1] - y[0])
    if rel:
        change = change / abs(y[0]) if y[0] else change  # from zero: the absolute change
    return _monotone(y, direction) and change >= minimum, float(change)


def claims(c: Context) -> list[Claim]:
    rows = []
    # (i) Cth -> electrochemical pole toward the imaginary axis
    sw = c.sweep("Cth_F")
    re = np.array([float(e["modes"].electrochemical["real"]) for e in sw])
    steps = np.diff(re)
    frac = float(np.mean(steps > 0)) if steps.size else 0.0
    ok = steps.size > 0 and frac == 1.0
    rows.append(Claim(
        "6.4.3-a", "6.4.3", "Increasing the battery capacitance Cth shifts the electrochemical pole closer to the "
        "imaginary axis, increasing the dominance of slow dynamics.",
        "fraction of steps of the configured Cth sweep (ascending) in which the real part of the electrochemical "
        "(largest Vc participation) pole moves toward 0; monotone (= 1) required",
        frac, 1.0, REPRODUCED if ok else (PARTLY if frac >= 0.5 else CONTRADICTED), "both",
        f"Cth {', '.join(g(x) for x in c.sweeps['Cth_F'])} F -> electrochemical pole "
        f"{', '.join(g(x) for x in re)} 1/s."))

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
        total, slow = modal_split(mv.sys, x0, u1, cv, complex(mv.electrochemical["real"], mv.electrochemical["imag"]))
        sag_qs.append(float((cv @ x0 + dv @ u0) - (cv @ x1 + dv @ u1)))
        sag_fast.append(-(total - slow))
    sag_qs, sag_fast = np.array(sag_qs), np.array(sag_fast)
    sag_ok, sag_ch = _trend(sag_qs, +1, minimum=SAG_AMPLIFIED)
    _, fast_ch = _trend(sag_fast, +1, minimum=SAG_AMPLIFIED)

    # the sag on the configured transient horizon: Vterm before the step minus its extreme after it, within
    # the simulated horizon (model.analysis.transient.step_metrics), and how much of the RC part has built up by then
    after = float(c.s["horizon_s"]) - c.t_step
    sag_hz = np.array([e["metrics"]["vterm_sag_V"] for e in sw])
    hz_ok, hz_ch = _trend(sag_hz, +1, minimum=SAG_AMPLIFIED)
    # the share of the electrochemical mode's part of the sag present at the end of the horizon (the drivetrain
    # modes have died out there when the time scales are separated)
    sag_end = np.array([e["metrics"]["vterm_before_V"] - e["metrics"]["vterm_final_V"] for e in sw])
    rc_part = sag_qs - sag_fast
    built = (sag_end - sag_fast) / np.where(rc_part == 0, 1.0, rc_part)
    tau_ec = np.array([float(e["modes"].electrochemical["time_constant_s"]) for e in sw])

    zeta = {k: np.array([e["modes"].drivetrain_zeta for e in c.sweep(k)]) for k in ("Rth_Ohm", "Rs_Ohm")}
    z_ok, z_ch = {}, {}
    for k in zeta:
        z_ok[k], z_ch[k] = _trend(zeta[k], -1) if np.all(np.isfinite(zeta[k])) else (False, math.nan)

    def _name(k):
        return k.split("_")[0]

    def _zeta_text(k):
        vals = c.sweeps[k]
        ch = z_ch[k]
        word = trend_word(-ch, TREND_REL)
        return (f"{_name(k)} {g(vals[0])} -> {g(vals[-1])} Ohm: drivetrain-pair damping ratio "
                f"{', '.join(g(x) for x in zeta[k])}, {word} (relative decrease {g(ch)})")

    def _effect(k):
        """What more of this impedance does to the pair's damping, from the numbers."""
        return {"rises": "more damping", "falls": "less damping", "flat": "no change in damping",
                "undefined": "an undefined damping ratio"}[trend_word(-z_ch[k], TREND_REL)]

    def _impedance_text(keys):
        return ("from the numbers, more battery impedance means " +
                " and ".join(f"{_effect(k)} through {_name(k)}" for k in keys))

    no_zeta = {k: f"not testable: the drivetrain pair has no damping ratio (l1 l2 <= 0, a pole at or right of the "
                  f"origin) somewhere on the {_name(k)} sweep" for k in zeta if not np.isfinite(z_ch[k])}
    zeta_rule = (f"the equivalent damping ratio of the drivetrain pair, -(l1 + l2)/(2 sqrt(l1 l2)) "
                 f"(model.analysis.modes.drivetrain_damping_ratio: < 1 complex pair, > 1 two real poles), decreases "
                 f"monotonically by >= {100 * TREND_REL:g} % (relative)")
    claim_b = ("Higher internal resistance Rth amplifies voltage sag, indirectly reducing electrical damping in the "
               "drivetrain.")
    damping_part = "damping part: " + _zeta_text("Rth_Ohm") + f" ({_impedance_text(['Rth_Ohm'])})."
    n = int(sag_ok) + int(z_ok["Rth_Ohm"])
    rows.append(Claim(
        "6.4.3-b", "6.4.3", claim_b,
        f"judged on the quasi-static horizon (the post-step equilibrium, t -> infinity; 6.4.3-b2 judges the "
        f"configured transient horizon): two parts over the Rth sweep: (1) the quasi-static terminal-voltage sag of "
        f"the load step, Vterm at the equilibrium before minus after, increases monotonically by >= "
        f"{100 * SAG_AMPLIFIED:g} %; (2) {zeta_rule} (6.4.3-c); both: reproduced, one: partly, neither: "
        "contradicted; measured: the relative increase of the quasi-static sag",
        sag_ch, SAG_AMPLIFIED, {2: REPRODUCED, 1: PARTLY, 0: CONTRADICTED}[n], "both",
        f"Rth {g(rth[0])} -> {g(rth[-1])} Ohm: quasi-static sag {', '.join(g(x) for x in sag_qs)} V (relative "
        f"change {g(sag_ch)}); of it, the transient part done by the drivetrain modes is "
        f"{', '.join(g(x) for x in sag_fast)} V (relative change {g(fast_ch)}), the rest builds up with the "
        f"electrochemical mode (tau {g(tau_ec.min())}-{g(tau_ec.max())} s); " + damping_part))

    n = int(hz_ok) + int(z_ok["Rth_Ohm"])
    slow_rc = tau_ec.min() > after
    rows.append(Claim(
        "6.4.3-b2", "6.4.3", claim_b,
        f"judged on the configured transient horizon (the load step's {g(after)} s after the step, as simulated for "
        f"the step-load figures; 6.4.3-b judges the equilibrium): two parts over the Rth sweep: (1) the "
        f"terminal-voltage sag within the horizon, Vterm before the step minus its extreme after it "
        f"(model.analysis.transient.step_metrics), increases monotonically by >= {100 * SAG_AMPLIFIED:g} %; (2) {zeta_rule} "
        "(6.4.3-c); both: reproduced, one: partly, neither: contradicted; measured: the relative increase of the sag "
        "within the horizon",
        hz_ch, SAG_AMPLIFIED, {2: REPRODUCED, 1: PARTLY, 0: CONTRADICTED}[n], "both",
        f"Rth {g(rth[0])} -> {g(rth[-1])} Ohm: sag within the {g(after)} s after the step "
        f"{', '.join(g(x) for x in sag_hz)} V (relative change {g(hz_ch)}), against the quasi-static "
        f"{g(sag_qs[0])}-{g(sag_qs[-1])} V; the electrochemical time constants {g(tau_ec.min())}-{g(tau_ec.max())} s "
        + (f"all exceed the horizon: at its end the electrochemical mode's part of the sag has built up only "
           f"{g(100 * built.min())}-{g(100 * built.max())} %"
           + (", so on this horizon the sag is the drivetrain modes' part plus the capacitor's early charge "
              "(about delta_i t/Cth), neither of which grows with Rth" if hz_ch < SAG_AMPLIFIED else "")
           if slow_rc else
           f"lie {'all' if tau_ec.max() <= after else 'partly'} within the horizon")
        + "; " + damping_part))

    if "Rth_Ohm" in no_zeta:
        rows.append(Claim("6.4.3-c", "6.4.3", "Higher Rth (amplifying voltage sag) indirectly reduces electrical damping "
                         "in the drivetrain.", no_zeta["Rth_Ohm"], None, None, NOT_TESTABLE, "both",
                         _zeta_text("Rth_Ohm") + "."))
    else:
        complex_at = [v for v, e in zip(rth, sw) if len(e["modes"].drivetrain) == 2 and np.all(
            np.abs(e["modes"].drivetrain["imag"]) > REAL_TOL * e["modes"].drivetrain["natural_freq_rad_s"])]
        pole_note = ("the pair is real at every Rth of the sweep (per-pole damping ratio 1 for both poles), so only the "
                     "pair ratio can show a change" if not complex_at else
                     f"the pair is complex at every Rth of the sweep (per-pole damping ratio "
                     f"{', '.join(g(float(e['modes'].drivetrain_min_damping)) for e in sw)})"
                     if len(complex_at) == len(rth) else
                     f"the pair is complex at Rth = {', '.join(g(v) for v in complex_at)} Ohm and real elsewhere on "
                     "the sweep")
        rows.append(Claim(
            "6.4.3-c", "6.4.3", "Higher Rth (amplifying voltage sag) indirectly reduces electrical damping in the "
            "drivetrain.",
            f"over the Rth sweep, {zeta_rule} (reproduced); otherwise contradicted; measured: the relative decrease",
            z_ch["Rth_Ohm"], TREND_REL, REPRODUCED if z_ok["Rth_Ohm"] else CONTRADICTED, "both",
            _zeta_text("Rth_Ohm") + f" ({_impedance_text(['Rth_Ohm'])}); {pole_note}."))

    if no_zeta:
        rows.append(Claim("6.4.3-d", "6.4.3", "The electromechanical pole pair becomes less damped as battery impedance "
                         "increases.", next(iter(no_zeta.values())), None, None, NOT_TESTABLE, "both",
                         _zeta_text("Rs_Ohm") + "; " + _zeta_text("Rth_Ohm") + "."))
    else:
        n_ok = sum(z_ok.values())
        rows.append(Claim(
            "6.4.3-d", "6.4.3", "The electromechanical pole pair becomes less damped as battery impedance increases.",
            f"over both the Rs and the Rth sweeps, {zeta_rule}: both (reproduced), one (partly), neither "
            "(contradicted); measured: the smaller of the two relative decreases",
            min(z_ch.values()), TREND_REL, {2: REPRODUCED, 1: PARTLY, 0: CONTRADICTED}[n_ok], "both",
            _zeta_text("Rs_Ohm") + "; " + _zeta_text("Rth_Ohm")
            + f"; {_impedance_text(['Rs_Ohm', 'Rth_Ohm'])} (the claim needs less damping through both)."))

    over = {k: np.array([e["metrics"]["overshoot_pct"] for e in c.sweep(k)]) for k in ("Rth_Ohm", "Rs_Ohm")}
    o_ok, o_ch = {}, {}
    for k in over:
        o_ok[k], o_ch[k] = _trend(over[k], +1, rel=False, minimum=OVERSHOOT_TREND_PP)
    n_ok = sum(o_ok.values())
    rows.append(Claim(
        "6.4.3-e", "6.4.3", "... leading to increased current overshoot under load disturbances.",
        f"current overshoot after the load step increases monotonically by >= {OVERSHOOT_TREND_PP:g} percentage "
        "points over both the Rs and the Rth sweeps (reproduced), over one (partly), over neither (contradicted); "
        "measured: the smaller of the two increases [pp]",
        min(o_ch.values()), OVERSHOOT_TREND_PP, {2: REPRODUCED, 1: PARTLY, 0: CONTRADICTED}[n_ok], "both",
        "; ".join(f"{k.split('_')[0]} sweep: overshoot {', '.join(g(x) for x in over[k])} %" for k in over) + "."))
    return rows

