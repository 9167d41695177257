"""Study 5, regenerative operation (paper Sections 6.4.4 and 8.2.3).

The same load step as :mod:`studies.step_load` with a negative torque (``studies.regen.T_load_step_Nm``;
everything else inherited from ``studies.step_load``), side by side with motoring.  The model is
linear, so the regen deviation from the operating point is the exact mirror of the motoring one
(``mirror_deviation_rel``, ~1e-12); the energy flows differ because losses are quadratic.

Energies (J) are integrated exactly (:mod:`model.energy`) over the window from the step to the end
of the horizon: ``battery_energy_J`` (at the terminals, positive = discharge), ``source_energy_J``
(out of the ideal ``Voc``), ``losses_J`` (Rth + Rs + Ra + friction), ``mechanical_energy_J``
(electromagnetic, ``Kt ia wm``), ``load_work_J`` (``T_load wm``, negative when the load drives).
Outputs: ``tables/regen.csv``, ``figures/regen.png``, ``logs/regen.{mcap,rrd}``.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

import model
from model import energy
from model.transient import step_metrics
from studies.common import (MODEL_NAMES, new_figure, save_figure, step_settings, step_simulation, write_csv,
                            write_study_logs)

CASES = ("motoring", "regen")


def window_energies(sim, p, formulation: str, t_step: float) -> dict[str, float]:
    e = energy.energies(sim, p, formulation)
    k0 = int(np.searchsorted(sim.t, t_step))
    d = e.iloc[-1] - e.iloc[k0]
    return {
        "battery_energy_J": float(d["E_battery_J"]),
        "source_energy_J": float(d["E_source_J"]),
        "losses_J": float(d["E_Rth_J"] + d["E_Rs_J"] + d["E_Ra_J"] + d["E_friction_J"]),
        "copper_losses_J": float(d["E_Ra_J"]),
        "battery_losses_J": float(d["E_Rth_J"] + d["E_Rs_J"]),
        "mechanical_energy_J": float(d["E_mechanical_J"]),
        "load_work_J": float(d["E_load_J"]),
    }


def simulations(p: model.Parameters, config: dict) -> dict:
    """``{(case, formulation): Simulation}`` for motoring and regen."""
    motoring, regen = step_settings(config, "step_load"), step_settings(config, "regen")
    return {(case, f): step_simulation(p, f, s) for case, s in (("motoring", motoring), ("regen", regen))
            for f in model.FORMULATIONS}


def compute(p: model.Parameters, config: dict) -> tuple[pd.DataFrame, dict]:
    sims = simulations(p, config)
    settings = {"motoring": step_settings(config, "step_load"), "regen": step_settings(config, "regen")}
    rows = []
    for (case, f), sim in sims.items():
        s = settings[case]
        other = sims[("regen" if case == "motoring" else "motoring", f)]
        rows.append({"case": case, "model": MODEL_NAMES[f], "formulation": f,
                     "T_load_before_Nm": s["T_load_before_Nm"], "T_load_after_Nm": s["T_load_step_Nm"],
                     "t_step_s": s["t_step_s"], "horizon_s": s["horizon_s"],
                     **step_metrics(sim, s["t_step_s"]), **window_energies(sim, p, f, s["t_step_s"]),
                     "mirror_deviation_rel": mirror_deviation(sim, other)})
    return pd.DataFrame(rows), sims


def mirror_deviation(a, b) -> float:
    """max |(a - x_op) + (b - x_op)| / max |a - x_op| over ia and wm, with x_op the pre-step state.

    0 when ``b`` is the exact mirror of ``a`` about the operating point (steps of opposite sign).
    Only meaningful when both start from the same state with opposite steps; otherwise it is large.
    """
    k = 0
    dev, scale = 0.0, 0.0
    for name in ("ia", "wm"):
        da, db = a[name] - a[name][k], b[name] - b[name][k]
        dev = max(dev, float(np.max(np.abs(da + db))))
        scale = max(scale, float(np.max(np.abs(da))))
    return dev / scale if scale else 0.0


def figure(sims: dict, p: model.Parameters, config: dict):
    fig, axes = new_figure(4, 1, size=(8, 9), sharex=True)
    t_step = step_settings(config)["t_step_s"]
    for case, color in (("motoring", "C0"), ("regen", "C3")):
        sim = sims[(case, "paper")]
        pw = energy.powers(sim, p, "paper")
        T = sim["T_load"][-1]
        for ax, y, label in zip(axes[:, 0], (sim["ia"], sim["wm"], sim["Vterm"], pw["P_battery_W"] / 1e3),
                                ("ia [A]", "wm [rad/s]", "Vterm [V]", "battery power [kW]")):
            ax.plot(sim.t, y, color=color, label=f"{case} (T_load -> {T:g} N m)")
            ax.set_ylabel(label)
    for ax in axes[:, 0]:
        ax.axvline(t_step, color="k", ls=":", lw=0.8)
        ax.grid(True, alpha=0.3)
    # the motoring response mirrored about the operating point: it lies on the regen curve
    mot = sims[("motoring", "paper")]
    for ax, name in zip(axes[:3, 0], ("ia", "wm", "Vterm")):
        y = mot[name]
        ax.plot(mot.t, 2 * y[0] - y, color="k", ls=(0, (2, 4)), lw=1.0,
                label="motoring mirrored about the operating point" if name == "ia" else None)
    axes[0, 0].legend(fontsize=8)
    axes[0, 0].set_title("Motoring vs regenerative load step (paper formulation, equilibrium start)")
    axes[-1, 0].set_xlabel("t [s]")
    return fig


def main(config: dict, table: str, fig_path: str, mcap: str, rrd: str, config_text: str | None = None) -> None:
    p = model.Parameters.from_config(config)
    df, sims = compute(p, config)
    write_csv(df, table)
    save_figure(figure(sims, p, config), fig_path)
    write_study_logs(sims[("regen", "paper")], p, "paper", "regen", mcap, rrd, step_settings(config, "regen"),
                     config_text)
