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
from studies import registry
from studies.common import MODEL_NAMES, load_step, step_settings, step_simulation, write_study_logs
from studies.output import new_figure, save_figure, write_csv
from studies.output.markdown import md_table


def report_section(t: dict, ctx: dict) -> list[str]:
    st = ctx["paper"]["statements"]
    regen = t["regen"]
    return ["## 5. Regenerative operation (Section 6.4.4)", "", f"Paper: \"{st['regen']}\".", "",
            md_table(regen[["case", "formulation", "T_load_after_Nm", "peak_current_A", "final_current_A",
                            "speed_drop_rad_s", "vterm_sag_V", "battery_energy_J", "source_energy_J", "losses_J",
                            "mechanical_energy_J", "load_work_J", "mirror_deviation_rel"]]), "",
            "`mirror_deviation_rel` ~ 0: in a linear model the regen deviation from the operating point is the exact "
            "mirror of the motoring one; only the energy terms (quadratic) differ.", "",
            "![regen](figures/regen.png)", ""]


STUDY = registry.Study(
    name="regen", order=50, category="5. Regenerative operation", reads=("step_load", "regen"),
    outputs={
        "table": registry.table("tables/regen.csv", "regen", golden=True,
                                columns=["case", "peak_current_A", "battery_energy_J", "losses_J",
                                         "mechanical_energy_J"]),
        "fig": registry.figure("figures/regen.png", "regen"),
        "mcap": registry.log("logs/regen.mcap"),
        "rrd": registry.log("logs/regen.rrd"),
    },
    report=report_section,
)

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


def simulations(p: model.Parameters, settings: dict) -> dict:
    """``{(case, formulation): Simulation}`` for motoring and regen (``settings``: the ``step_load``
    and ``regen`` sections, or the whole ``config["studies"]``)."""
    motoring, regen = step_settings(settings, "step_load"), step_settings(settings, "regen")
    return {(case, f): step_simulation(p, f, s) for case, s in (("motoring", motoring), ("regen", regen))
            for f in model.FORMULATIONS}


def compute(p: model.Parameters, settings: dict) -> tuple[pd.DataFrame, dict, dict]:
    """Table, ``{(case, formulation): Simulation}`` and the no-step baselines by formulation
    (``settings``: ``{"step_load": ..., "regen": ...}``, :meth:`STUDY.settings`)."""
    sims = simulations(p, settings)
    cases = {"motoring": step_settings(settings, "step_load"), "regen": step_settings(settings, "regen")}
    base = cases["motoring"]
    baselines = {f: load_step(p, f, T_before=base["T_load_before_Nm"], T_after=base["T_load_before_Nm"],
                              t_step=base["t_step_s"], horizon=base["horizon_s"], dt=base["dt_s"], start=base["start"])
                 for f in model.FORMULATIONS}                    # same start, no step
    rows = []
    for (case, f), sim in sims.items():
        s = cases[case]
        other = sims[("regen" if case == "motoring" else "motoring", f)]
        rows.append({"case": case, "model": MODEL_NAMES[f], "formulation": f,
                     "T_load_before_Nm": s["T_load_before_Nm"], "T_load_after_Nm": s["T_load_step_Nm"],
                     "t_step_s": s["t_step_s"], "horizon_s": s["horizon_s"],
                     **step_metrics(sim, s["t_step_s"]), **window_energies(sim, p, f, s["t_step_s"]),
                     "mirror_deviation_rel": mirror_deviation(sim, other, s["t_step_s"], baselines[f])})
    return pd.DataFrame(rows), sims, baselines


def mirror_deviation(a, b, t_step: float, baseline=None) -> float:
    """How far ``b`` is from the mirror image of ``a``, relative to ``a``'s excursion, over ia and wm.

    ``max |(a - c) + (b - c)| / max |a - c|`` after the step, where ``c`` is ``baseline`` (the same
    start with no step) or, without one, the pre-step sample held constant.  By superposition it is
    0 (to rounding) for steps of opposite sign from the same state: with ``baseline`` for any start;
    without, only from an equilibrium (otherwise the start-up transient still running after the
    step is counted).
    """
    k = int(np.searchsorted(a.t, t_step))
    dev, scale = 0.0, 0.0
    for name in ("ia", "wm"):
        c = baseline[name][k:] if baseline is not None else a[name][k]
        da, db = a[name][k:] - c, b[name][k:] - c
        dev = max(dev, float(np.max(np.abs(da + db))))
        scale = max(scale, float(np.max(np.abs(da))))
    return dev / scale if scale else 0.0


def figure(sims: dict, p: model.Parameters, settings: dict, baseline):
    fig, axes = new_figure(4, 1, size=(8, 9), sharex=True)
    t_step = step_settings(settings)["t_step_s"]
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
    # the motoring response mirrored about the pre-step operating point: it lies on the regen curve
    mot = sims[("motoring", "paper")]
    k = int(np.searchsorted(mot.t, t_step))
    for ax, name in zip(axes[:3, 0], ("ia", "wm", "Vterm")):
        y, c = mot[name][k:], baseline[name][k:]
        ax.plot(mot.t[k:], 2 * c - y, color="k", ls=(0, (2, 4)), lw=1.0,
                label="motoring mirrored about the no-step response" if name == "ia" else None)
    axes[0, 0].legend(fontsize=8)
    axes[0, 0].set_title(f"Motoring vs regenerative load step (paper formulation, {step_settings(settings)['start']} start)")
    axes[-1, 0].set_xlabel("t [s]")
    return fig


def main(config: dict, outputs: dict, config_text: str | None = None) -> None:
    p = model.Parameters.from_config(config)
    s = STUDY.settings(config)
    df, sims, baselines = compute(p, s)
    write_csv(df, outputs["table"])
    save_figure(figure(sims, p, s, baselines["paper"]), outputs["fig"])
    write_study_logs(sims[("regen", "paper")], p, "paper", "regen", outputs["mcap"], outputs["rrd"],
                     step_settings(s, "regen"), config_text)


if __name__ == "__main__":  # python -m studies.regen --help
    raise SystemExit(registry.cli(STUDY))
