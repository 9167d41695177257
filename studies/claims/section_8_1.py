"""Claims audit, Section 8.1 (conclusions): 8.1-a, the "minor underdamped oscillation consistent with
the complex conjugate pair of system poles"."""

from __future__ import annotations

from .shared import CONTRADICTED, PARTLY, REPRODUCED, Claim, Context, Modes, poles_str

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
        f"oscillation(s); {_complex_pairs_text(c)}.")]


def _complex_pairs_text(c: Context) -> str:
    """Which of the models compared in the paper's Fig. 12 (unified, drivetrain-only; and the drivetrain
    with Rs) have a complex pair at these parameters: computed, never assumed."""
    models = (("the unified model", c.modes), ("the drivetrain-only model", c.modes_dt),
              ("the drivetrain with Rs", c.modes_dt_rs))
    have = [(name, m) for name, m in models if len(m.complex_dynamic)]
    if not have:
        return "none of the unified, drivetrain-only and drivetrain-with-Rs models has a complex pair"
    text = "; ".join(f"{name} has the complex pair {poles_str(Modes.poles(m.complex_dynamic))}" for name, m in have)
    if len(have) == 1:
        text = f"the only complex pair among the unified, drivetrain-only and drivetrain-with-Rs models: {text}"
    return text

