"""Claims audit, Section 6.4.2 (time scales): 6.4.2-a to 6.4.2-c.

Four separated time scales with the participation-factor labels, the electrochemical time
constant against the drivetrain's, and whether the battery's delay makes the current oscillate
(against the same drivetrain with ``Rs`` but no RC pair, :meth:`Context.drivetrain_step`).
"""

from __future__ import annotations

import numpy as np

from model.analysis.transient import step_metrics

from .shared import (CONTRADICTED, LONGER_TIME_CONSTANT, PARTLY, REPRODUCED, SCALE_SEPARATION, Claim, Context, g,
                     poles_str)

SECTION = "6.4.2"


def claims(c: Context) -> list[Claim]:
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
    rows.append(Claim(
        "6.4.2-a", "6.4.2", "Four distinct, separated time scales: fast electrical, intermediate "
        "electromechanical, slow electrochemical, very slow energy (SOC integrator).",
        f"min ratio of successive natural frequencies of the dynamic modes >= {SCALE_SEPARATION:g}, one pole at the "
        f"origin, and participation-factor labels fast->slow = {expected} (both: reproduced; one: partly)",
        min_ratio, SCALE_SEPARATION, v, "both",
        f"natural frequencies {', '.join(g(x) for x in wn)} rad/s + origin (successive ratios "
        f"{', '.join(g(x) for x in ratios)}); labels {labels}."))

    tau_ec = float(c.modes.electrochemical["time_constant_s"])
    tau_dt = 1.0 / c.modes.drivetrain_min_decay
    r = tau_ec / tau_dt
    rows.append(Claim(
        "6.4.2-b", "6.4.2", "Following a step load disturbance, motor current responds almost instantaneously, "
        "while the capacitor voltage evolves over a significantly longer time constant.",
        f"time constant of the electrochemical (Vc) mode / slowest drivetrain time constant >= "
        f"{LONGER_TIME_CONSTANT:g}",
        r, LONGER_TIME_CONSTANT, REPRODUCED if r >= LONGER_TIME_CONSTANT else CONTRADICTED, "both",
        f"electrochemical time constant {g(tau_ec)} s vs slowest drivetrain time constant {g(tau_dt)} s "
        f"(ratio {g(r)})."))

    m = c.metrics("paper")
    osc = m["ia_oscillation_count"]
    osc_rs = step_metrics(c.drivetrain_step(include_Rs=True), c.t_step)["ia_oscillation_count"]
    if osc >= 1 and osc > osc_rs:
        v = REPRODUCED
    elif osc >= 1:
        v = PARTLY
    else:
        v = CONTRADICTED
    rows.append(Claim(
        "6.4.2-c", "6.4.2", "This delayed voltage response introduces a temporary energy imbalance that "
        "manifests as underdamped current oscillations.",
        "sign changes of ia - ia_final beyond the 2 % band after the load step >= 1 and more than in the same "
        "drivetrain with Rs but no RC pair (reproduced: oscillations caused by the RC delay); oscillations also "
        "without the RC pair (partly); none (contradicted)",
        float(osc), 1.0, v, "both",
        f"{osc} oscillation(s) in the unified model, {osc_rs} in the drivetrain with Rs only; overshoot "
        f"{g(m['overshoot_pct'])} %; unified dynamic poles {poles_str(c.modes.poles(c.modes.dynamic))}."))
    return rows

