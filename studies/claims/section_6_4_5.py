"""Claims audit, Section 6.4.5 (what ignoring the battery costs): 6.4.5-a to 6.4.5-c.

The drivetrain-only model against the unified one: decay rates and pair damping ratios of the
drivetrain modes, and the current stress of the same load step (:func:`model.transient.step_metrics`
on both, the drivetrain-only step from :meth:`Context.drivetrain_step`).
"""

from __future__ import annotations

import numpy as np

from model.transient import step_metrics

from .shared import (CONTRADICTED, MARGIN_REL, NOT_TESTABLE, PARTLY, REPRODUCED, STRESS_REL, Claim, Context, g)

SECTION = "6.4.5"


def claims(c: Context) -> list[Claim]:
    rows = []
    dec_dt, dec_uni = c.modes_dt.drivetrain_min_decay, c.modes.drivetrain_min_decay
    z_dt, z_uni = c.modes_dt.drivetrain_zeta, c.modes.drivetrain_zeta
    claim = "Ignoring electrochemical (battery) dynamics can lead to overly optimistic stability margins."
    if dec_uni <= 0 or not (np.isfinite(z_dt) and np.isfinite(z_uni)):
        rows.append(Claim("6.4.5-a", "6.4.5", claim, "not testable: a model has a drivetrain pole at or right of the "
                         "origin, so no margin or damping ratio to compare", None, None, NOT_TESTABLE, "both",
                         f"slowest drivetrain decay {g(dec_dt)} vs {g(dec_uni)} 1/s; pair damping {g(z_dt)} vs "
                         f"{g(z_uni)}."))
    else:
        ratio = dec_dt / dec_uni
        opt_decay = ratio >= 1 + MARGIN_REL
        opt_zeta = z_dt >= z_uni + MARGIN_REL * z_uni
        n = int(opt_decay) + int(opt_zeta)
        rows.append(Claim(
            "6.4.5-a", "6.4.5", claim,
            f"drivetrain_only vs unified drivetrain modes: slowest decay rate ratio dt/unified >= {1 + MARGIN_REL:g} "
            f"and drivetrain-pair damping ratio (model.modes.drivetrain_damping_ratio) dt >= unified x "
            f"{1 + MARGIN_REL:g} (both optimistic: reproduced; one: partly; neither: contradicted); measured: the "
            "decay-rate ratio",
            ratio, 1 + MARGIN_REL, {2: REPRODUCED, 1: PARTLY, 0: CONTRADICTED}[n], "both",
            f"slowest drivetrain decay {g(dec_dt)} 1/s (drivetrain only) vs {g(dec_uni)} 1/s (unified); pair "
            f"damping {g(z_dt)} vs {g(z_uni)}; the unified model also has the slow RC pole "
            f"{g(float(c.modes.electrochemical['real']))} 1/s."))

    m_uni = c.metrics("paper")
    m_dt = step_metrics(c.drivetrain_step(), c.t_step)
    ex_uni = abs(m_uni["peak_current_A"] - m_uni["final_current_A"])
    ex_dt = abs(m_dt["peak_current_A"] - m_dt["final_current_A"])
    claim = ("Ignoring battery dynamics leads to inaccurate prediction of (underestimates) current stress during "
             "sudden torque demands.")
    if m_dt["peak_current_A"] == 0:
        rows.append(Claim("6.4.5-b", "6.4.5", claim, "not testable: the drivetrain-only peak current is 0 (no step)",
                         None, None, NOT_TESTABLE, "both", f"peak ia {g(m_uni['peak_current_A'])} A unified vs 0 A."))
    else:
        ratio = abs(m_uni["peak_current_A"]) / abs(m_dt["peak_current_A"])
        higher_peak = ratio >= 1 + STRESS_REL
        higher_excess = ex_uni > ex_dt * (1 + STRESS_REL) + 1e-9 * max(abs(m_uni["final_current_A"]), 1.0)
        n = int(higher_peak) + int(higher_excess)
        rows.append(Claim(
            "6.4.5-b", "6.4.5", claim,
            f"after the configured load step, each model from its own start (model.transient.step_metrics on both): "
            f"|peak ia| unified / drivetrain_only >= {1 + STRESS_REL:g} and the transient excess |peak - final| is "
            "larger in the unified model (both: reproduced; one: partly; neither: contradicted); measured: the peak "
            "ratio",
            ratio, 1 + STRESS_REL, {2: REPRODUCED, 1: PARTLY, 0: CONTRADICTED}[n], "both",
            f"peak ia {g(m_uni['peak_current_A'])} A unified vs {g(m_dt['peak_current_A'])} A drivetrain only (ratio "
            f"{g(ratio)}); excess over the final value {g(ex_uni)} vs {g(ex_dt)} A (overshoot "
            f"{g(m_uni['overshoot_pct'])} % vs {g(m_dt['overshoot_pct'])} %)."))

    rows.append(Claim(
        "6.4.5-c", "6.4.5", "The unified framework provides a critical foundation for co-design of motor "
        "controllers and battery management systems.",
        "not testable: a statement about usefulness for future design work, with no model quantity attached",
        None, None, NOT_TESTABLE, "both", "No model quantity decides it."))
    return rows

