"""Study 5, regenerative operation (paper Sections 6.4.4 and 8.2.3).

The same load step as :mod:`studies.step_load` with a negative torque (``studies.regen.T_load_step_Nm``;
everything else inherited from ``studies.step_load``), side by side with motoring.  The model is
linear, so the regen deviation from the operating point is the exact mirror of the motoring one
(``mirror_deviation_rel``, ~1e-12); the energy flows differ because losses are quadratic.

Caveat: the "regen" case is *overrunning*, not braking a vehicle: a negative load torque drives the
shaft above its no-load speed at a fixed ``Voc`` (``max_speed_rad_s``), so the back-EMF exceeds the
terminal voltage and the current reverses.  There is no vehicle, no inverter control and no
braking command in the model.

Energies (J) are integrated exactly (:mod:`model.analysis.energy`) over the window from the step to the end
of the horizon: ``battery_energy_J`` (at the terminals, positive = discharge), ``source_energy_J``
(out of the ideal ``Voc``), ``losses_J`` (Rth + Rs + Ra + friction), ``mechanical_energy_J``
(electromagnetic, ``Kt ia wm``), ``load_work_J`` (``T_load wm``, negative when the load drives),
``cth_stored_energy_J`` (``Cth Vc^2 / 2`` at the step), ``capacitor_energy_J`` (released by ``Cth``
over the window, positive = discharge) and ``capacitor_share`` (``capacitor_energy_J`` over the
supply ``capacitor_energy_J + source_energy_J``; above 1 when the capacitor absorbs more than the
source still delivers).  In the paper's formulation ``Cth`` hangs from the internal node to ground
and ``Vc`` is ~``Voc``, so ``cth_stored_energy_J`` is of the order of the pack's whole energy and the
capacitor supplies most of a short window; in the series Thevenin circuit (identical at the
terminals) ``Cth`` holds only the RC-pair voltage and the source supplies everything.  The split
between source and capacitor is a property of the topology, not observable at the terminals; the
window matters too (over the 3600 s SOC run the source supplies most: ``capacitor_share`` in
``tables/energy_balance.csv``).

When the terminal-voltage sag happens (:func:`sag_timing`): ``ia_rise_90pct_s`` (time for ``ia``
to cover 90 % of its change to the post-step equilibrium), ``electrical_time_constant_s`` (the
fastest pole's) and ``vterm_sag_at_electrical_tau_V`` (the sag one electrical time constant after
the step): the sag follows ``ia``, which rises on the electromechanical time scale.
Outputs: ``tables/regen.csv``, ``figures/regen.png``, ``logs/regen.{mcap,rrd}``.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

import model
from model.analysis import energy
from model.analysis.transient import step_metrics
from studies import registry
from studies.common import MODEL_NAMES, load_step, step_settings, step_simulation, write_study_logs
from studies.output import new_figure, save_figure, write_csv
from studies.output.markdown import md_table


def report_section(t: dict, ctx: dict) -> list[str]:
    st = ctx["paper"]["statements"]
    regen = t["regen"]
    return ["## Regenerative operation (Section 6.4.4)", "", f"Paper: \"{st['regen']}\".", "",
            md_table(regen[["case", "formulation", "T_load_after_Nm", "peak_current_A", "final_current_A",
                            "speed_drop_rad_s", "vterm_sag_V", "battery_energy_J", "source_energy_J", "losses_J",
                            "mechanical_energy_J", "load_work_J", "mirror_deviation_rel"]]), "",
            "`mirror_deviation_rel` ~ 0: in a linear model the regen deviation from the operating point is the exact "
            "mirror of the motoring one; only the energy terms (quadratic) differ. `speed_drop_rad_s` and "
            "`final_current_A` are end-of-horizon values; the horizon-independent ones are the `equilibrium_*` columns.", "",
            "Caveat: the \"regen\" case is overrunning (a negative load torque drives the shaft above its no-load "
            "speed at a fixed `Voc`), not braking a vehicle.", "",
            "Who supplies the energy over the window after the step (`capacitor_share`: the share released by `Cth`), "
            "and when the terminal voltage sags (it follows `ia`):", "",
            md_table(regen[["case", "formulation", "cth_stored_energy_J", "capacitor_energy_J", "source_energy_J",
                            "capacitor_share", "ia_rise_90pct_s", "electrical_time_constant_s",
                            "vterm_sag_at_electrical_tau_V", "vterm_sag_V"]]), "",
            "The two formulations are identical at the terminals; the split between the ideal source and `Cth` "
            "depends on where `Cth` sits (node to ground in the paper's Fig. 3, in series in the Thevenin circuit) "
            "and on the window, so it cannot be read from the terminals.", "",
            "![regen](figures/regen.png)", ""]


STUDY = registry.Study(
    name="regen", order=50, category="Regenerative operation", reads=("step_load", "regen"),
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
    stored = energy.powers(sim, p, formulation)["E_Cth_J"].to_numpy()
    released = float(stored[k0] - stored[-1])                 # out of Cth over the window
    supply = released + float(d["E_source_J"])
    return {
        "battery_energy_J": float(d["E_battery_J"]),
        "source_energy_J": float(d["E_source_J"]),
        "losses_J": float(d["E_Rth_J"] + d["E_Rs_J"] + d["E_Ra_J"] + d["E_friction_J"]),
        "copper_losses_J": float(d["E_Ra_J"]),
        "battery_losses_J": float(d["E_Rth_J"] + d["E_Rs_J"]),
        "mechanical_energy_J": float(d["E_mechanical_J"]),
        "load_work_J": float(d["E_load_J"]),
        "cth_stored_energy_J": float(stored[k0]),
        "capacitor_energy_J": released,
        "capacitor_share": released / supply if supply else float("nan"),
    }


def sag_timing(sim, sys, t_step: float, ia_equilibrium: float) -> dict[str, float]:
    """When the terminal-voltage sag happens: it follows ``ia``, so it is timed on ``ia``.

    ``ia_rise_90pct_s``: time from the step until ``ia`` first covers 90 % of its change to the
    post-step equilibrium (sampled, to the grid step); ``electrical_time_constant_s``: the time
    constant of the fastest pole of ``sys``; ``vterm_sag_at_electrical_tau_V``: ``Vterm`` before the
    step minus ``Vterm`` one electrical time constant after it (linear interpolation between samples).
    """
    t, ia, vt = sim.t, sim["ia"], sim["Vterm"]
    k0 = int(np.searchsorted(t, t_step))
    change = ia_equilibrium - ia[k0]
    done = np.nonzero((ia[k0:] - ia[k0]) / change >= 0.9)[0] if change else np.array([], int)
    tau = float(model.modes(sys)["time_constant_s"].min())
    return {"ia_rise_90pct_s": float(t[k0 + done[0]] - t[k0]) if done.size else float("nan"),
            "electrical_time_constant_s": tau,
            "vterm_sag_at_electrical_tau_V": float(vt[k0] - np.interp(t[k0] + tau, t, vt))}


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
                     **(m := step_metrics(sim, s["t_step_s"])), **window_energies(sim, p, f, s["t_step_s"]),
                     **sag_timing(sim, model.unified(p, f), s["t_step_s"], m["equilibrium_current_A"]),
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
    # a fixed layout (that of the constrained layout at the paper's values): one draw in savefig, not two
    fig, axes = new_figure(4, 1, size=(8, 9), layout=None, sharex=True)
    fig.subplots_adjust(left=0.08, right=0.99, bottom=0.052, top=0.972, hspace=0.07)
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
    from studies import cli

    raise SystemExit(cli.main(STUDY))
