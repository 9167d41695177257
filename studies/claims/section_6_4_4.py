"""Claims audit, Section 6.4.4 (regenerative operation): 6.4.4-a to 6.4.4-c.

The node voltage and the current under the regen step (per formulation), the regen study's own
mirror metric (:func:`studies.regen.mirror_deviation`) and the energy asymmetry
(:func:`model.analysis.energy.energies`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

import model
from model.core.statespace import node_voltage
from studies.regen import mirror_deviation

from .shared import (ROUNDING, CONTRADICTED, ENERGY_ASYMMETRY, ENERGY_ASYMMETRY_MIN, MIRROR_ASYMMETRY, NODE_TEXT, NOT_TESTABLE,
                     PARTLY, REPRODUCED, Claim, Context, g)

SECTION = "6.4.4"


def claims(c: Context) -> list[Claim]:
    rows = []
    dm = c.s["T_load_step_Nm"] - c.s["T_load_before_Nm"]
    dr = c.r["T_load_step_Nm"] - c.r["T_load_before_Nm"]
    k = dr / dm if dm else math.nan

    # (a) regen: the capacitor voltage rises, the current reverses; per formulation, compared like with
    # like on the internal node voltage (Vc for the paper, Voc - Vc for Thevenin)
    for f in model.FORMULATIONS:
        sim = c.step(f, "regen")
        mr = c.metrics(f, "regen")
        k0 = int(np.nonzero(sim.t >= c.t_step)[0][0])
        vn = node_voltage(sim["Vc"], sim["Voc"], f)
        dvn = float(vn[-1] - vn[k0])
        reversed_ = mr["final_current_A"] < 0  # the current flows into the battery: it charges
        n = int(reversed_) + int(dvn > 0)
        rows.append(Claim(
            "6.4.4-a", "6.4.4", "During regenerative operation the motor injects energy back into the battery, "
            "resulting in a rise in capacitor voltage and reversal of current direction.",
            f"{NODE_TEXT}: under the configured regen step, its change node(end) - node(before) > 0 and ia(end) < 0, "
            "i.e. the battery charges (both: reproduced; one: partly; none: contradicted); measured: the change of "
            "the node voltage [V]",
            dvn, 0.0, {2: REPRODUCED, 1: PARTLY, 0: CONTRADICTED}[n], f,
            f"T_load {g(c.r['T_load_before_Nm'])} -> {g(c.r['T_load_step_Nm'])} N m: ia {g(mr['initial_current_A'])} "
            f"-> {g(mr['final_current_A'])} A, the node voltage changes by {g(dvn)} V"
            + ("" if f == "paper" else f" (the state Vc, the RC-pair voltage, by {g(mr['vc_change_V'])} V)")
            + "."))

    if not (dm and dr):
        for cid in ("6.4.4-b", "6.4.4-c"):
            rows.append(Claim(cid, "6.4.4", "Regen vs motoring asymmetry (trajectories / energy).",
                             "not testable: the configured motoring or regen step has zero size", None, None,
                             NOT_TESTABLE, "both", f"delta_T motoring {g(dm)} N m, regen {g(dr)} N m."))
        return rows

    # (b) trajectories: the regen study's mirror deviation (studies.regen.mirror_deviation, about the
    # unstepped baseline) of the regen response from the motoring one, the motoring excursion scaled to
    # the regen step size (k = delta_T_regen / delta_T_motoring; k = -1 in the configured study)
    worst, where = 0.0, ""
    for f in model.FORMULATIONS:
        base, mot, reg = c.step(f, "baseline"), c.step(f, "motoring"), c.step(f, "regen")
        if k != -1:  # the motoring excursion rescaled: base + (-k) (mot - base)
            mot = dataclasses.replace(mot, x=base.x - k * (mot.x - base.x), y=base.y - k * (mot.y - base.y),
                                      u=base.u - k * (mot.u - base.u))
        dev = mirror_deviation(mot, reg, c.t_step, baseline=base)
        if dev >= worst:
            worst, where = dev, f
    rows.append(Claim(
        "6.4.4-b", "6.4.4", "The transient response during regenerative braking differs noticeably from motoring "
        "operation, particularly in the voltage and current trajectories.",
        f"studies.regen.mirror_deviation of the regen response from the motoring one (max over ia and wm of "
        f"|d_regen - k d_motoring| / max|k d_motoring|, d = response minus the unstepped baseline, k = delta_T_regen / "
        f"delta_T_motoring), max over both formulations; >= {MIRROR_ASYMMETRY} means the trajectories differ "
        "(reproduced), below: they are scaled mirror images (contradicted)",
        worst, MIRROR_ASYMMETRY, REPRODUCED if worst >= MIRROR_ASYMMETRY else CONTRADICTED, "both",
        (f"largest mirror deviation {g(worst)} of the excursion ({where} formulation, k = {g(k)})" if worst >= ROUNDING
         else f"mirror deviation below {ROUNDING:g} of the excursion in both formulations (rounding level), k = {g(k)}")
        + "; a linear model "
        "obeys superposition, so the regen excursion is k times the motoring one up to rounding, and so are the "
        "voltages (Vc, Vterm: linear in the state, driven by ia)."))

    # (c) energy flow: battery terminal energy drawn in motoring vs recovered in regen.  The
    # terminal power Vterm*ia is the same in both formulations at constant Voc (paper used).
    e = {}
    for which in ("baseline", "motoring", "regen"):
        en = model.analysis.energy.energies(c.step("paper", which), c.p, "paper").iloc[-1]
        e[which] = (float(en["E_battery_J"]), float(en["E_source_J"]))

    def _asym(i):
        a, b = e["motoring"][i] - e["baseline"][i], e["regen"][i] - e["baseline"][i]
        return a, b, (abs(a - b / k) / max(abs(a), abs(b / k)) if a or b else 0.0)

    dE_m, dE_r, asym = _asym(0)
    _, _, asym_src = _asym(1)
    if asym >= ENERGY_ASYMMETRY:
        v = REPRODUCED
    elif asym >= ENERGY_ASYMMETRY_MIN:
        v = PARTLY
    else:
        v = CONTRADICTED
    rows.append(Claim(
        "6.4.4-c", "6.4.4", "Simulations under negative load torque reveal asymmetric energy flow behaviour, "
        "arising from the interaction between electrochemical storage and electromechanical energy conversion.",
        "battery-terminal energy over the horizon, minus the unstepped baseline: asymmetry |dE_motoring - "
        f"dE_regen/k| / max(|dE_motoring|, |dE_regen/k|) >= {ENERGY_ASYMMETRY} (reproduced), >= "
        f"{ENERGY_ASYMMETRY_MIN} (partly: present, only through the quadratic losses), else contradicted",
        asym, ENERGY_ASYMMETRY, v, "both",
        f"extra battery energy {g(dE_m)} J drawn in motoring vs {g(dE_r)} J in regen (asymmetry {g(asym)}); "
        "the linear parts cancel exactly; the rest is the even term delta_Vterm * delta_ia (the sag lowers the "
        "power drawn in motoring, the voltage rise raises the power returned in regen); the energy taken from the "
        f"ideal source Voc is linear in the state and mirrors exactly (asymmetry "
        f"{g(asym_src) if asym_src >= ROUNDING else f'below {ROUNDING:g}, rounding level'})."))
    return rows

