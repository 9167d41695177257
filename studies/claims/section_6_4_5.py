"""Claims audit, Section 6.4.5 (what ignoring the battery costs): 6.4.5-a to 6.4.5-d.

Decay rates and pair damping ratios of the drivetrain modes, with each battery element isolated:
6.4.5-a the electrochemical dynamics (``drivetrain_only(include_Rs=True)`` against the unified
model), 6.4.5-a2 the series resistance ``Rs`` (``drivetrain_only`` against
``drivetrain_only(include_Rs=True)``); 6.4.5-b the current stress of the same load step
(:func:`model.analysis.transient.step_metrics` on both, the drivetrain-only step from
:meth:`Context.drivetrain_step`); 6.4.5-d the closed-loop margins of a speed controller designed on
the drivetrain-only model, evaluated on the drivetrain-only and on the unified model
(:func:`model.control.margin_comparison`, at the ``studies.control`` operating point; ``docs/control.md``).
"""

from __future__ import annotations

import numpy as np

from model import control as mc
from model.analysis.transient import step_metrics

from .shared import (CONTRADICTED, CONTROL_MARGINS, CONTROL_OPTIMISTIC_SHARE, MARGIN_REL, NOT_TESTABLE, PARTLY,
                     REPRODUCED, STRESS_REL, Claim, Context, Modes, g)

SECTION = "6.4.5"


def _margin_row(cid: str, claim: str, ignored: Modes, kept: Modes, ignored_name: str, kept_name: str,
                what: str, note: str) -> Claim:
    """Does the model without an element (``ignored``) give optimistic margins against the model with it
    (``kept``)?  Slowest drivetrain decay rate ratio ignored/kept >= 1 + MARGIN_REL, and drivetrain-pair
    damping ratio ignored >= kept x (1 + MARGIN_REL): both reproduced, one partly, neither contradicted."""
    dec_i, dec_k = ignored.drivetrain_min_decay, kept.drivetrain_min_decay
    z_i, z_k = ignored.drivetrain_zeta, kept.drivetrain_zeta
    if dec_k <= 0 or dec_i <= 0 or not (np.isfinite(z_i) and np.isfinite(z_k)):
        return Claim(cid, SECTION, claim, f"not testable ({what}): a model has a drivetrain pole at or right of "
                     "the origin, so no margin or damping ratio to compare", None, None, NOT_TESTABLE, "both",
                     f"slowest drivetrain decay {g(dec_i)} ({ignored_name}) vs {g(dec_k)} 1/s ({kept_name}); pair "
                     f"damping {g(z_i)} vs {g(z_k)}.")
    ratio, z_ratio = dec_i / dec_k, z_i / z_k
    opt_decay = ratio >= 1 + MARGIN_REL
    opt_zeta = z_i >= z_k + MARGIN_REL * z_k
    n = int(opt_decay) + int(opt_zeta)

    def _word(r):
        return "optimistic" if r >= 1 + MARGIN_REL else "pessimistic" if r <= 1 / (1 + MARGIN_REL) else "the same"

    return Claim(
        cid, SECTION, claim,
        f"{what}: {ignored_name} vs {kept_name} drivetrain modes: slowest decay rate ratio {ignored_name}/{kept_name} "
        f">= {1 + MARGIN_REL:g} and drivetrain-pair damping ratio (model.analysis.modes.drivetrain_damping_ratio) "
        f"{ignored_name} >= {kept_name} x {1 + MARGIN_REL:g} (both optimistic: reproduced; one: partly; neither: "
        "contradicted); measured: the decay-rate ratio",
        ratio, 1 + MARGIN_REL, {2: REPRODUCED, 1: PARTLY, 0: CONTRADICTED}[n], "both",
        f"slowest drivetrain decay {g(dec_i)} 1/s ({ignored_name}) vs {g(dec_k)} 1/s ({kept_name}), ratio {g(ratio)}: "
        f"{_word(ratio)}; pair damping {g(z_i)} vs {g(z_k)}, ratio {g(z_ratio)}: {_word(z_ratio)}{note}.")


def _rc_note(c: Context) -> str:
    """Where the electrochemical (largest Vc participation) mode sits: apart from the drivetrain pair (then it
    is a battery mode and not counted as a drivetrain margin) or inside it."""
    ec = complex(c.modes.electrochemical["real"], c.modes.electrochemical["imag"])
    dt = c.modes.drivetrain_poles
    if np.min(np.abs(dt - ec)) <= 1e-9 * max(abs(ec), 1.0):
        return (f"; the electrochemical mode (largest Vc participation, {g(ec.real)} 1/s real part) is one of the "
                "drivetrain pair here, mixed into it")
    return (f"; the unified model also has the RC pole {g(ec.real)} 1/s, apart from the drivetrain pair (a battery "
            "mode, not counted as a drivetrain margin)")


def claims(c: Context) -> list[Claim]:
    rows = []
    claim = "Ignoring electrochemical (battery) dynamics can lead to overly optimistic stability margins."
    # 6.4.5-a: the electrochemical dynamics (the Rth || Cth pair) alone: the drivetrain with Rs (a static
    # resistance, no state) against the unified model.  6.4.5-a2: the series resistance Rs alone: the
    # ideal-source drivetrain against the drivetrain with Rs.
    rows.append(_margin_row(
        "6.4.5-a", claim, c.modes_dt_rs, c.modes, "drivetrain_only(include_Rs=True)", "unified",
        "the electrochemical dynamics, the Rth||Cth pair alone: the drivetrain with Rs (its static series resistance) "
        "vs the unified model",
        _rc_note(c)))
    rows.append(_margin_row(
        "6.4.5-a2", claim,
        c.modes_dt, c.modes_dt_rs, "drivetrain_only", "drivetrain_only(include_Rs=True)",
        "the battery's series resistance Rs alone (a static element, not electrochemical dynamics): the ideal-source "
        "drivetrain vs the drivetrain with Rs",
        f" (Rs = {g(c.p.battery.Rs)} Ohm)"))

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
            f"after the configured load step, each model from its own start (model.analysis.transient.step_metrics on both): "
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
    rows.append(_control_row(c))
    return rows


_MARGIN_TEXT = {"gain_margin_db": ("gain margin", "dB"), "phase_margin_deg": ("phase margin", "deg"),
                "delay_margin_s": ("delay margin", "s"), "stability_margin": ("vector margin", "")}
#: the margins of the element split (removing the RC pair alone, then Rs), with the unit they are printed in
_SPLIT = (("phase_margin_deg", "phase margin", 1.0, "deg"), ("delay_margin_s", "delay margin", 1e3, "ms"))


def _optimistic(a: float, b: float) -> bool:
    """The drivetrain-only margin ``a`` larger than the unified one ``b`` by the factor 1 + MARGIN_REL."""
    if np.isinf(a):
        return not np.isinf(b)
    return bool(a >= (1 + MARGIN_REL) * b)


def gain_margin_text(m: dict) -> str:
    """The gain margin named and signed so that it cannot be misread: ``no phase crossover (gain margin inf)``,
    ``gain-increase margin 2 (+6.02 dB)`` or ``gain-reduction margin 0.206 (-13.7 dB)`` (a loop that a
    gain *reduction* by that factor destabilises; ``model.analysis.margins``, ``gain_margin_signed_db``)."""
    if not np.isfinite(m["gain_margin_db"]):
        return "no phase crossover (gain margin inf)"
    kind = "increase" if m["gain_margin"] >= 1 else "reduction"
    return f"gain-{kind} margin {g(m['gain_margin'])} ({m['gain_margin_signed_db']:+.4g} dB)"


def element_split(m: dict, rule: str) -> dict:
    """``{margin: (d_RC, d_Rs)}`` for one duty rule, from :func:`model.control.margin_comparison` over
    :data:`model.control.ELEMENT_PLANTS`: ``d_RC`` the change from removing only the RC pair (unified ->
    drivetrain_with_Rs), ``d_Rs`` the change from then removing Rs (drivetrain_with_Rs -> drivetrain_only), each
    relative to the fuller model's margin (``(simpler - fuller) / fuller``): negative, the simpler model has the
    smaller margin (it is pessimistic); below ``MARGIN_REL`` in size, the element does not move the margin by the
    audit's own rule."""
    uni, rs, dt = (m[(rule, plant)] for plant in mc.ELEMENT_PLANTS[::-1])
    return {k: ((rs[k] - uni[k]) / abs(uni[k]), (dt[k] - rs[k]) / abs(rs[k])) for k, *_ in _SPLIT}


def _effect(changes: list[float]) -> str:
    """What removing an element does to the split margins, by the audit's ``MARGIN_REL`` rule."""
    if all(abs(d) < MARGIN_REL for d in changes):
        return f"does not move them (every change below {100 * MARGIN_REL:g} %)"
    if all(d <= -MARGIN_REL for d in changes):
        return "makes the simpler model's margins pessimistic (removing it lowers every one)"
    if all(d >= MARGIN_REL for d in changes):
        return "makes the simpler model's margins optimistic (removing it raises every one)"
    return "moves them, not all the same way"


def _split_text(m: dict) -> str:
    """The element split as a sentence: per duty rule and margin, the absolute and relative change from
    removing only the RC pair and from removing Rs, then what each element does (:func:`_effect`)."""
    uni = {rule: m[(rule, "unified")] for rule in mc.DUTY_RULES}
    rs = {rule: m[(rule, "drivetrain_with_Rs")] for rule in mc.DUTY_RULES}
    parts, rc, rsd = [], [], []
    for rule in mc.DUTY_RULES:
        split = element_split(m, rule)
        words = []
        for k, name, scale, unit in _SPLIT:
            d_rc, d_rs = split[k]
            rc.append(d_rc)
            rsd.append(d_rs)
            words.append(f"{name} {d_rc * abs(uni[rule][k]) * scale:+.3g} {unit} ({100 * d_rc:+.2g} %) removing only "
                         f"the RC pair, {d_rs * abs(rs[rule][k]) * scale:+.3g} {unit} ({100 * d_rs:+.2g} %) removing Rs")
        parts.append(f"{rule}: " + ", ".join(words))
    return (f"{'; '.join(parts)}. So the series resistance Rs {_effect(rsd).replace('them', 'the margins')}, and the RC "
            f"pair (Rth||Cth, the electrochemical dynamics) {_effect(rc).replace('them', 'the margins')}")


def _control_row(c: Context) -> Claim:
    """6.4.5-d: a cascaded PI designed on the drivetrain-only model, its closed-loop margins on the
    drivetrain-only against the unified model, for both duty rules; with the element split (the
    drivetrain with Rs between them: what removing only the RC pair, and then Rs, does to the margins)."""
    claim = "Ignoring electrochemical (battery) dynamics can lead to overly optimistic stability margins."
    s = mc.with_defaults(c.settings.get("control"))
    w0, T0 = s["wm_ref_rad_s"], s["T_load_Nm"]
    test = (f"closed loop: a cascaded PI (model.control.design_pi, bandwidth separation wc_i = "
            f"{g(s['current_bandwidth_factor'])} Ra/La, wc_w = wc_i/{g(s['speed_separation'])}) designed on the "
            f"drivetrain-only model at wm_ref = {g(w0)} rad/s, T_load = {g(T0)} N m (studies.control), evaluated on the "
            "drivetrain-only and on the unified model (battery -> inverter -> drivetrain), loop cut at the plant input "
            "(the duty cycle), for both duty rules (nominal duty = Va_cmd/Voc; measured DC-link feed-forward "
            "duty = Va_cmd/Vf); each of the gain margin (|dB|, the distance to the nearest destabilising gain change "
            "either way), phase margin, delay margin and vector margin "
            f"min|1 + L| (control.stability_margins, model.control.margins) counts as optimistic when the "
            f"drivetrain-only value is >= {1 + MARGIN_REL:g} x the unified one (an infinite gain margin against a finite "
            "one counts; an unstable unified loop makes all margins of that rule optimistic); measured: the share of "
            f"the {2 * len(CONTROL_MARGINS)} (rule, margin) pairs that are optimistic; all ({CONTROL_OPTIMISTIC_SHARE:g}): "
            "reproduced; some: partly; none: contradicted. Evidence also splits the change between the battery's "
            "elements: the same loop on the drivetrain with Rs only (model.control.ELEMENT_PLANTS)")
    try:
        m = mc.margin_comparison(c.p, s, plants=mc.ELEMENT_PLANTS)
    except ValueError as e:                     # no operating point: the drive cannot run at wm_ref under T_load
        return Claim("6.4.5-d", SECTION, claim, test, None, None, NOT_TESTABLE, "both", f"not testable: {e}.")
    if not all(m[("stable", r, "drivetrain_only")] for r in mc.DUTY_RULES):
        return Claim("6.4.5-d", SECTION, claim, test, None, None, NOT_TESTABLE, "both",
                     "not testable: the controller does not stabilise its own design model, the drivetrain-only one.")
    flags, parts = [], []
    for rule in mc.DUTY_RULES:
        a_m, b_m = m[(rule, "drivetrain_only")], m[(rule, "unified")]
        unstable = not m[("stable", rule, "unified")]
        words = []
        for k in CONTROL_MARGINS:
            a, b = a_m[k], b_m[k]
            if k == "phase_margin_deg":
                a, b = abs(a), abs(b)
            opt = True if unstable else _optimistic(a, b)
            flags.append(opt)
            word = "optimistic" if opt else ("pessimistic" if _optimistic(b, a) else "the same")
            if k == "gain_margin_db":
                words.append(f"{gain_margin_text(a_m)} vs {gain_margin_text(b_m)} ({word})")
                continue
            name, unit = _MARGIN_TEXT[k]
            words.append(f"{name} {g(a)} vs {g(b)}{' ' + unit if unit else ''} ({word})")
        parts.append(f"{rule} duty rule{' (the unified closed loop is unstable)' if unstable else ''}: "
                     + ", ".join(words))
    share = float(np.mean(flags))
    verdict = REPRODUCED if share >= CONTROL_OPTIMISTIC_SHARE else PARTLY if share > 0 else CONTRADICTED
    gist = ("no margin is smaller on the unified model: ignoring the battery is not optimistic here" if share == 0 else
            "every margin is smaller on the unified model: ignoring the battery is optimistic" if share >= 1 else
            "some margins are smaller on the unified model, the others not")
    return Claim("6.4.5-d", SECTION, claim, test, share, CONTROL_OPTIMISTIC_SHARE, verdict, "both",
                 f"drivetrain-only vs unified: {'; '.join(parts)}; {g(share * len(flags))} of {len(flags)} optimistic "
                 f"({gist}). Element split (the margins on the drivetrain with Rs only, model.control.ELEMENT_PLANTS; "
                 f"each change of the simpler model against the fuller one): {_split_text(m)}.")
