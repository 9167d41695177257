"""Transient metrics of a load step, measured on a simulated trajectory.

Definitions (all measured on the sampled, exact trajectory; ``k0`` is the last sample before the
step at ``t_step``, "final" is the last sample of the horizon):

- ``initial_current_A``  ia just before the step;  ``final_current_A``  ia at the horizon end;
- ``peak_current_A``     the extreme of ia after the step in the direction of the change
  (max for an increase, min for a decrease);
- ``overshoot_pct``      ``100 * (peak - final) / (final - initial)``, >= 0 (0: no overshoot);
- ``settling_time_2pct_s`` time after the step from which ia stays within 2 % of
  ``|final - initial|`` of the final value (0 if it never leaves the band);
- ``speed_drop_rad_s``   ``wm(before) - wm(final)`` (negative: the speed rose, as in regen);
- ``min_speed_rad_s``, ``max_speed_rad_s`` after the step;
- ``vterm_sag_V``        ``Vterm(before) - extreme Vterm`` after the step, the extreme taken in the
  direction of the change (min when Vterm falls, max when it rises: negative in regen);
- ``vc_change_V``        ``Vc(final) - Vc(before)``;  ``vc_initial_rate_V_s`` dVc/dt just after
  the step (the step cannot move ``Vc`` instantly: it is a capacitor voltage);
- ``soc_change``         ``SOC(final) - SOC(0)`` over the whole horizon.
(``Vc``, ``SOC`` and ``Vterm`` metrics are present only when the model has those signals, so the
drivetrain-only model is measured with the same function.)
- ``ia_oscillation_count`` sign changes of ``ia - final`` after the step beyond the 2 % band: 0 for
  a response without oscillation.
"""

from __future__ import annotations

import numpy as np

from .simulate import Simulation

__all__ = ["step_metrics", "SETTLING_BAND"]

SETTLING_BAND = 0.02


def step_metrics(sim: Simulation, t_step: float) -> dict[str, float]:
    t = sim.t
    after = t >= t_step
    if not after.any() or after.all():
        raise ValueError(f"t_step = {t_step}: must lie inside the simulated horizon ({t[0]}, {t[-1]})")
    k0 = int(np.nonzero(after)[0][0])          # first sample with the new input
    ia, wm = sim["ia"], sim["wm"]
    i0, i_final = float(ia[k0]), float(ia[-1])  # ia is continuous: ia[k0] is the pre-step value
    change = i_final - i0
    seg = ia[k0:]
    peak = float(seg.max() if change >= 0 else seg.min())
    overshoot = 100.0 * max(0.0, (peak - i_final) / change) if change != 0 else 0.0
    band = SETTLING_BAND * abs(change)
    outside = np.nonzero(np.abs(seg - i_final) > band)[0]
    settling = float(t[k0 + outside[-1] + 1] - t[k0]) if outside.size and k0 + outside[-1] + 1 < t.size else 0.0
    dev = seg - i_final
    big = dev[np.abs(dev) > band]
    oscillations = int(np.sum(np.diff(np.sign(big)) != 0)) if big.size > 1 else 0
    out = {
        "initial_current_A": i0,
        "peak_current_A": peak,
        "final_current_A": i_final,
        "overshoot_pct": overshoot,
        "settling_time_2pct_s": settling,
        "ia_oscillation_count": oscillations,
        "initial_speed_rad_s": float(wm[k0]),
        "final_speed_rad_s": float(wm[-1]),
        "speed_drop_rad_s": float(wm[k0] - wm[-1]),
        "min_speed_rad_s": float(wm[k0:].min()),
        "max_speed_rad_s": float(wm[k0:].max()),
    }
    names = sim.outputs + sim.states
    if "Vc" in names:
        vc = sim["Vc"]
        out["vc_change_V"] = float(vc[-1] - vc[k0])
        out["vc_initial_rate_V_s"] = float((vc[k0 + 1] - vc[k0]) / (t[k0 + 1] - t[k0]))
    if "SOC" in names:
        out["soc_change"] = float(sim["SOC"][-1] - sim["SOC"][0])
    if "Vterm" in names:
        vt = sim["Vterm"]
        before = float(vt[k0 - 1]) if k0 > 0 else float(vt[k0])
        # the extreme in the direction of the change: a dip when loading, a rise in regen
        extreme = float(vt[k0:].min() if vt[-1] <= before else vt[k0:].max())
        out["vterm_before_V"] = before
        out["vterm_sag_V"] = before - extreme
        out["vterm_final_V"] = float(vt[-1])
    return out
