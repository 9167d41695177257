"""Claims audit, Section 6.3 (stability and bandwidth): 6.3-a, 6.3-b.

6.3-a: every dynamic mode decays, one pole at the origin (the SOC integrator).  6.3-b: the
``Voc -> wm`` bandwidth (:func:`model.bandwidth`) against the speed at which ``wm`` follows a
``Voc`` step in the same model (:func:`model.transient.rise_time`), per formulation, and whether
the two formulations agree on it.
"""

from __future__ import annotations

import math

import numpy as np

import model
from model.frequency import evaluate, minimal_channel
from model.modes import LABELS, ORIGIN_TOL
from model.transient import rise_time

from .shared import (BANDWIDTH_FACTOR, CONTRADICTED, NOT_TESTABLE, PARTLY, REPRODUCED, VOC_STEP_REL, Claim, Context,
                     g, poles_str)

SECTION = "6.3"


def stability_verdict(max_dynamic_real: float, n_origin: int, origin_label: str | None) -> str:
    """Verdict of 6.3-a from the largest real part of the non-origin poles [1/s], the number of
    poles at the origin and the mode label of the origin pole: reproduced when every dynamic mode
    decays and exactly one pole, labelled energy (SOC), sits at the origin; else contradicted."""
    stable = max_dynamic_real < 0 and n_origin == 1
    return REPRODUCED if stable and origin_label == LABELS["SOC"] else CONTRADICTED


def claims(c: Context) -> list[Claim]:
    rows = []
    dyn = c.modes.dynamic
    max_re = float(dyn["real"].max()) if len(dyn) else math.nan
    n0 = c.modes.n_origin
    origin_label = c.modes.df.loc[c.modes.df["natural_freq_rad_s"] <= ORIGIN_TOL, "mode"].iloc[0] if n0 == 1 else None
    soc_at_origin = origin_label == LABELS["SOC"]
    rows.append(Claim(
        "6.3-a", "6.3", "All dynamic modes possess negative real parts; the remaining pole at the origin is the "
        "SOC integrator: stable with one marginally stable mode.",
        "max real part of the non-origin poles < 0 and exactly one pole at the origin, labelled energy (SOC)",
        max_re, 0.0, stability_verdict(max_re, n0, origin_label), "both",
        f"poles {poles_str(c.modes.poles(c.modes.df))}; {n0} at the origin "
        f"({'SOC' if soc_at_origin else 'not SOC'}); slowest dynamic decay {g(-max_re)} 1/s."))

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
            reason = f"the model is not stable (max real part {g(max_re)} 1/s): no settled response to compare with"
        else:
            try:
                bw = model.bandwidth(sys, "Voc", "wm")
                reason = "" if np.isfinite(bw) else "|G(jw)| never falls 3 dB below |G(0)|"
            except ValueError as err:  # no DC gain or no -3 dB point: not measurable
                reason = str(err)
        if not reason:
            Voc = c.p.battery.Voc
            t63 = rise_time(sys, [Voc, T0], [Voc * (1 + VOC_STEP_REL), T0], "wm",
                            integrators={"SOC": c.p.initial_state.SOC})
            if not np.isfinite(t63):
                reason = "wm never reaches 63 % of its change after a Voc step"
        if reason:
            rows.append(Claim("6.3-b", "6.3", claim, f"not testable: {reason}", None, None, NOT_TESTABLE, f,
                             reason + "."))
            continue
        bws[f] = bw
        g0 = abs(model.dc_gain(sys, "Voc", "wm"))
        mag = np.abs(evaluate(minimal_channel(sys, "Voc", "wm"), 1j * omega))
        peak_db = 20 * np.log10(mag.max() / g0)
        prod = bw * t63
        ok = 1 / BANDWIDTH_FACTOR <= prod <= BANDWIDTH_FACTOR
        rows.append(Claim(
            "6.3-b", "6.3", claim,
            f"bandwidth x t63 within [1/{BANDWIDTH_FACTOR:g}, {BANDWIDTH_FACTOR:g}] (1 for a first-order lag), with the "
            f"Voc -> wm -3 dB bandwidth and t63 the 63 % rise time of wm after a {100 * VOC_STEP_REL:g} % Voc step from "
            "the equilibrium, simulated in the same model: the bandwidth is the speed at which wm follows Voc "
            "(reproduced); otherwise contradicted",
            prod, 1 / BANDWIDTH_FACTOR, REPRODUCED if ok else CONTRADICTED, f,
            f"bandwidth {g(bw)} rad/s (1/bandwidth {g(1 / bw)} s) vs t63 {g(t63)} s (product {g(prod)}); "
            f"electromechanical mode {g(w_em)} rad/s, 1/(Rth Cth) = {g(1 / tau_th)} rad/s; peak |G|/|G(0)| on "
            f"the Bode grid {g(peak_db)} dB"
            + ("; Voc reaches the motor terminals directly." if f == "thevenin" else
               "; Voc enters only through dVc/dt, i.e. the Rth Cth low-pass, which sets both the bandwidth and the "
               "speed of wm's response here (see the 'both' row)." if abs(math.log(bw * tau_th)) <= math.log(BANDWIDTH_FACTOR)
               else "; Voc enters only through dVc/dt, the Rth Cth low-pass, which does not limit the response here.")))

    if len(bws) == 2:
        ratio = bws["paper"] / bws["thevenin"]
        agree = 1 / BANDWIDTH_FACTOR <= ratio <= BANDWIDTH_FACTOR
        rows.append(Claim(
            "6.3-b", "6.3", claim,
            f"the Voc -> wm bandwidth is a property of the powertrain: the two formulations (the same circuit at "
            f"constant Voc: same poles, same load responses) give bandwidths within a factor {BANDWIDTH_FACTOR:g} "
            "(reproduced); they differ: partly (each is its own model's response speed, see the per-formulation rows, "
            "but the number depends on where the formulation injects Voc); measured: bandwidth paper / thevenin",
            ratio, 1 / BANDWIDTH_FACTOR, REPRODUCED if agree else PARTLY, "both",
            f"bandwidth {g(bws['paper'])} rad/s in the paper's formulation (x Rth Cth = {g(bws['paper'] * tau_th)}) vs "
            f"{g(bws['thevenin'])} rad/s in the Thevenin one (/ electromechanical mode = {g(bws['thevenin'] / w_em)}): "
            f"ratio {g(ratio)}"
            + ("; the RC pair does not filter Voc below the drivetrain's own bandwidth, so the formulations agree."
               if agree else
               "; the paper's value is the battery's Rth Cth low-pass, an artefact of feeding Voc only through dVc/dt "
               "(the series Thevenin circuit applies Voc to the terminals): it does not describe how fast the "
               "drivetrain responds." if abs(math.log(bws["paper"] * tau_th)) <= math.log(BANDWIDTH_FACTOR) else
               "; where the formulation injects Voc (into the RC node through Rth, or in series with the RC pair) "
               "changes the channel, and so its bandwidth, though the poles are the same.")))
    else:
        rows.append(Claim("6.3-b", "6.3", claim, "not testable: a formulation's bandwidth could not be measured",
                         None, None, NOT_TESTABLE, "both", "See the per-formulation rows."))
    return rows

