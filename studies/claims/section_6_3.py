"""Claims audit, Section 6.3 (stability and bandwidth): 6.3-a, 6.3-b.

6.3-a: every dynamic mode decays, one pole at the origin (the SOC integrator).  6.3-b: per
formulation, does the ``Voc -> wm`` bandwidth (:func:`model.bandwidth`) describe how fast ``wm``
follows a ``Voc`` step in the same model?  1/bandwidth must predict the 63 % rise time
(:func:`model.analysis.transient.rise_time`) tightly, and the response must be first-order-like (no resonant
peak, :func:`model.analysis.frequency.resonant_peak_db`; no overshoot, :func:`model.analysis.transient.step_overshoot_pct`); and
whether the two formulations agree on the bandwidth.
"""

from __future__ import annotations

import math

import numpy as np

import model
from model.analysis.modes import LABELS, ORIGIN_TOL
from model.analysis.transient import rise_time

from .shared import (BANDWIDTH_FACTOR, CONTRADICTED, FIRST_ORDER_OVERSHOOT_PCT, FIRST_ORDER_PEAK_DB, NOT_TESTABLE,
                     PARTLY, REPRODUCED, RESPONSE_TIME_TOL, VOC_STEP_REL, Claim, Context, g, poles_str,
                     resonant_peak_db, step_overshoot_pct)

SECTION = "6.3"


def stability_verdict(max_dynamic_real: float, n_origin: int, origin_label: str | None) -> str:
    """Verdict of 6.3-a from the largest real part of the non-origin poles [1/s], the number of
    poles at the origin and the mode label of the origin pole: reproduced when every dynamic mode
    decays and exactly one pole, labelled energy (SOC), sits at the origin; else contradicted."""
    stable = max_dynamic_real < 0 and n_origin == 1
    return REPRODUCED if stable and origin_label == LABELS["SOC"] else CONTRADICTED


def bandwidth_verdict(error: float, peak_db: float, overshoot_pct: float) -> str:
    """Verdict of a per-formulation 6.3-b row: reproduced when 1/bandwidth predicts t63 within
    :data:`RESPONSE_TIME_TOL` (``error = |bandwidth x t63 - 1|``) and the response is first-order-like
    (resonant peak <= :data:`FIRST_ORDER_PEAK_DB` dB, overshoot <= :data:`FIRST_ORDER_OVERSHOOT_PCT` %);
    otherwise contradicted."""
    first_order = peak_db <= FIRST_ORDER_PEAK_DB and overshoot_pct <= FIRST_ORDER_OVERSHOOT_PCT
    return REPRODUCED if error <= RESPONSE_TIME_TOL and first_order else CONTRADICTED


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
        peak_db, w_peak = resonant_peak_db(sys, "Voc", "wm")
        over = step_overshoot_pct(sys, [Voc, T0], [Voc * (1 + VOC_STEP_REL), T0], "wm",
                                  integrators={"SOC": c.p.initial_state.SOC})
        prod = bw * t63
        err = abs(prod - 1.0)
        verdict = bandwidth_verdict(err, peak_db, over)
        fails = []
        if err > RESPONSE_TIME_TOL:
            fails.append(f"1/bandwidth misses t63 by {g(100 * err)} %")
        if peak_db > FIRST_ORDER_PEAK_DB:
            fails.append(f"|G| has a resonant peak {g(peak_db)} dB above |G(0)| at {g(w_peak)} rad/s")
        if over > FIRST_ORDER_OVERSHOOT_PCT:
            fails.append(f"wm overshoots by {g(over)} %")
        cx = c.modes.complex_dynamic
        cause = (f" (the complex pair {poles_str(c.modes.poles(cx))})" if len(cx) and (
            peak_db > FIRST_ORDER_PEAK_DB or over > FIRST_ORDER_OVERSHOOT_PCT) else "")
        diagnosis = (("; fails: " + ", ".join(fails) + cause) if fails else
                     "; first-order-like, and 1/bandwidth predicts t63")
        peak_text = (f"|G| never exceeds |G(0)| (max {g(peak_db)} dB)" if peak_db <= 0 else
                     f"peak |G|/|G(0)| {g(peak_db)} dB at {g(w_peak)} rad/s")
        rows.append(Claim(
            "6.3-b", "6.3", claim,
            f"does one number, the Voc -> wm -3 dB bandwidth, give wm's response speed after a "
            f"{100 * VOC_STEP_REL:g} % Voc step from the equilibrium (simulated in the same model)? reproduced when "
            f"1/bandwidth predicts the 63 % rise time t63 within {100 * RESPONSE_TIME_TOL:g} % (|bandwidth x t63 - 1| "
            f"<= {RESPONSE_TIME_TOL:g}; 0 for a first-order lag) and the response is first-order-like: no resonant "
            f"peak of |G(jw)| above |G(0)| by more than {FIRST_ORDER_PEAK_DB:g} dB at any frequency and no wm "
            f"overshoot above {FIRST_ORDER_OVERSHOOT_PCT:g} %; otherwise contradicted; measured: |bandwidth x t63 - 1|",
            err, RESPONSE_TIME_TOL, verdict, f,
            f"bandwidth {g(bw)} rad/s (1/bandwidth {g(1 / bw)} s) vs t63 {g(t63)} s (product {g(prod)}, prediction "
            f"error {g(100 * err)} %); {peak_text}; wm overshoot "
            f"{g(over)} %{diagnosis}; electromechanical mode {g(w_em)} rad/s, 1/(Rth Cth) = {g(1 / tau_th)} rad/s"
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

