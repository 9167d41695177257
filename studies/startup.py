"""Study: start-up from the paper's initial state (Section 5.3: at rest, ``Vc0 = Voc``, ``T_load = 0``).

The paper's Simulink run starts here: ``Voc`` is applied to a motor at rest, so the armature
current rushes in (limited only by ``La`` and ``Ra + Rs``) before the back-EMF builds up.

Caveat: this is a direct-on-line start through a unity inverter with no current limit (the
DC-equivalent drivetrain sees the battery terminals directly), not the start of a physical
drive, whose inverter would limit the current.  The inrush (``peak_current_A``, thousands of
amperes at the paper's values) and the terminal-voltage dip (``min_vterm_V``) are properties of
that idealisation; read them as such.
Outputs: ``tables/startup.csv`` (one row per formulation), ``figures/startup.png``,
``logs/startup.{mcap,rrd}``.  Model functions: :func:`model.unified`, :func:`model.core.simulate`,
:func:`model.initial_state_vector`.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

import model
from studies import registry
from studies.common import FORMULATION_LABEL, MODEL_NAMES, write_study_logs
from studies.output import new_figure, save_figure, write_csv
from studies.output.markdown import md_table
from studies.settings import check_time_grid


def report_section(t: dict, ctx: dict) -> list[str]:
    """Part of the step-load section (no heading of its own)."""
    st = t["startup"]
    return ["Start-up from the paper's initial state:", "", md_table(st), "",
            f"Caveat: the inrush of {st['peak_current_A'].max():.0f} A with the terminal voltage down to "
            f"{st['min_vterm_V'].min():.1f} V is a direct-on-line start through a unity inverter with no current "
            "limit, not a physical drive (a real inverter limits the current).", "",
            "![startup](figures/startup.png)", ""]


STUDY = registry.Study(
    name="startup", order=45, category="Step load", reads=("startup",),
    outputs={
        "table": registry.table("tables/startup.csv", "startup", golden=True, columns=["peak_current_A"]),
        "fig": registry.figure("figures/startup.png", "startup"),
        "mcap": registry.log("logs/startup.mcap"),
        "rrd": registry.log("logs/startup.rrd"),
    },
    report=report_section,
)


def check_settings(s: dict) -> None:
    """The rule of ``studies.startup`` (``STUDY.check``): its time grid (:func:`studies.settings.check_time_grid`)."""
    check_time_grid("startup", s)


def simulation(p: model.Parameters, formulation: str, s: dict) -> model.Simulation:
    sys = model.unified(p, formulation, extended=True)
    t = model.time_grid(s["horizon_s"], s["dt_s"])
    u = model.step_inputs(t, p.battery.Voc, 0.0, 0.0, 0.0)
    return model.simulate(sys, t, u, model.initial_state_vector(p, formulation),
                          meta={"formulation": formulation, "start": "paper"})


def metrics(sim: model.Simulation, wm_ref: float) -> dict[str, float]:
    ia, wm, t = sim["ia"], sim["wm"], sim.t
    k = int(np.argmax(ia))
    reach = np.nonzero(wm >= 0.9 * wm_ref)[0] if wm_ref > 0 else np.array([], int)
    return {
        "peak_current_A": float(ia[k]), "t_peak_current_s": float(t[k]),
        "final_current_A": float(ia[-1]), "final_speed_rad_s": float(wm[-1]),
        "equilibrium_speed_rad_s": float(wm_ref),
        "t_90pct_speed_s": float(t[reach[0]]) if reach.size else np.nan,
        "min_vterm_V": float(sim["Vterm"].min()), "soc_change": float(sim["SOC"][-1] - sim["SOC"][0]),
    }


def compute(p: model.Parameters, s: dict) -> tuple[pd.DataFrame, dict]:
    rows, sims = [], {}
    for f in model.FORMULATIONS:
        sims[f] = sim = simulation(p, f, s)
        x_eq, _ = model.equilibrium(model.unified(p, f), np.array([p.battery.Voc, 0.0]), {"SOC": p.initial_state.SOC})
        rows.append({"model": MODEL_NAMES[f], "formulation": f, "horizon_s": s["horizon_s"], **metrics(sim, x_eq[2])})
    return pd.DataFrame(rows), sims


def figure(sims: dict):
    # a fixed layout (that of the constrained layout at the paper's values): one draw in savefig, not two
    fig, axes = new_figure(4, 1, size=(8, 8), layout=None, sharex=True)
    fig.subplots_adjust(left=0.105, right=0.99, bottom=0.059, top=0.968, hspace=0.08)
    for f, style in (("paper", "-"), ("thevenin", "--")):
        sim = sims[f]
        for ax, (name, label) in zip(axes[:, 0], [("ia", "ia [A]"), ("wm", "wm [rad/s]"), ("Vterm", "Vterm [V]"),
                                                   ("SOC", "SOC [-]")]):
            ax.plot(sim.t, sim[name], style, label=FORMULATION_LABEL[f])
            ax.set_ylabel(label)
            ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    axes[0, 0].set_title("Start-up from the paper's initial state (at rest, Vc = Voc, T_load = 0)")
    axes[-1, 0].set_xlabel("t [s]")
    return fig


def main(config: dict, outputs: dict, config_text: str | None = None) -> None:
    p = model.Parameters.from_config(config)
    s = STUDY.settings(config)
    df, sims = compute(p, s)
    write_csv(df, outputs["table"])
    save_figure(figure(sims), outputs["fig"])
    write_study_logs(sims["paper"], p, "paper", "startup", outputs["mcap"], outputs["rrd"], s, config_text)


if __name__ == "__main__":  # python -m studies.startup --help
    from studies import cli

    raise SystemExit(cli.main(STUDY))
