"""Claims audit, Section 8.1 (conclusions): 8.1-a, the "minor underdamped oscillation consistent with
the complex conjugate pair of system poles"."""

from __future__ import annotations

from .shared import CONTRADICTED, PARTLY, REPRODUCED, Claim, Context, poles_str

SECTION = "8.1"


def claims(c: Context) -> list[Claim]:
    cx = c.modes.complex_dynamic
    zeta = float(c.modes.dynamic["damping_ratio"].min())
    osc = c.metrics("paper")["ia_oscillation_count"]
    if len(cx) and zeta < 1 and osc >= 1:
        v = REPRODUCED
    elif len(cx) and zeta < 1:
        v = PARTLY
    else:
        v = CONTRADICTED
    return [Claim(
        "8.1-a", "8.1", "The time response showed a minor underdamped oscillation consistent with the complex "
        "conjugate pair of system poles.",
        "the unified model has a complex pair (min damping ratio of the dynamic poles < 1) and ia oscillates "
        "after the load step (reproduced); pair without a visible oscillation (partly); no complex pair "
        "(contradicted); measured: min damping ratio",
        zeta, 1.0, v, "both",
        f"unified dynamic poles {poles_str(c.modes.poles(c.modes.dynamic))}: {len(cx)} complex; {osc} current "
        f"oscillation(s); the only complex pair in the paper's Fig. 12 is the drivetrain-only one "
        f"{poles_str(c.modes_dt.drivetrain_poles)}.")]

