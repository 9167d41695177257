"""Study 4, step load torque (paper Section 6.2, Figs. 9-11).

The load torque steps from ``T_load_before_Nm`` to ``T_load_step_Nm`` at ``t_step_s`` at constant
``Voc``.  Two starts are simulated: ``equilibrium`` (the drive settled at the pre-step load) and
``paper`` (the paper's initial state: at rest with ``Vc = Voc``, so the start-up transient runs
first); ``studies.step_load.start`` chooses the one the figures and logs show (default
``equilibrium``).  Both formulations are simulated; for a torque step at constant ``Voc`` they give
the same ``ia``, ``wm``, ``SOC`` and ``Vterm``.

Outputs: ``tables/step_load.csv`` (one row per formulation and start, metrics defined in
:mod:`model.analysis.transient`), ``figures/step_load.png`` (Fig. 10), ``figures/soc.png`` (Fig. 11,
long horizon), ``logs/step_load.{mcap,rrd}``.

Two kinds of column, named as such in the report and the README:

- horizon-independent: ``equilibrium_current_A``, ``equilibrium_speed_rad_s``,
  ``equilibrium_speed_drop_rad_s``, ``equilibrium_vterm_sag_V`` (the equilibrium under the post-step
  inputs, :func:`model.equilibrium`; where the step leads, whatever the horizon);
- end-of-horizon: ``final_current_A``, ``final_speed_rad_s``, ``speed_drop_rad_s`` (at ``horizon_s``;
  the slow electrochemical mode, ``Rth Cth`` = 200 s at the paper's values, is still running, so
  ``speed_drop_rad_s`` falls short of ``equilibrium_speed_drop_rad_s``), and the extremes
  ``peak_current_A``, ``vterm_sag_V`` over the horizon.

``settling_time_2pct_s`` and ``overshoot_pct`` are measured on ``ia`` (2 % band around its
end-of-horizon value), not on ``wm`` or ``Vterm``.  The terminal-voltage sag follows ``ia`` (it is
``Rs`` times the current change, plus the slow RC part), so it builds up on the electromechanical
time scale, not within the electrical time constant (the timing is in ``tables/regen.csv``:
``ia_rise_90pct_s``, ``vterm_sag_at_electrical_tau_V``).
Model functions: :func:`model.unified`, :func:`model.core.simulate`, :func:`model.analysis.transient.step_metrics`.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

import model
from model.analysis.transient import step_metrics
from studies import registry
from studies.common import FORMULATION_LABEL, MODEL_NAMES, step_simulation, write_study_logs
from studies.output import new_figure, save_figure, write_csv
from studies.output.markdown import md_table
from studies.settings import ConfigError, check_time_grid


def report_section(t: dict, ctx: dict) -> list[str]:
    st = ctx["paper"]["statements"]
    step = t["step_load"]
    return ["## Step load (Section 6.2, Figs. 10-11)", "",
            f"Paper: \"{st['underdamped']}\"; \"{st['vc_drop']}\".", "",
            md_table(step[["formulation", "start", "initial_current_A", "peak_current_A", "final_current_A",
                           "overshoot_pct", "settling_time_2pct_s", "ia_oscillation_count", "speed_drop_rad_s",
                           "vterm_sag_V", "vc_change_V", "vc_initial_rate_V_s", "soc_change"]]), "",
            "Horizon-independent (the equilibrium under the post-step load): `equilibrium_current_A`, "
            "`equilibrium_speed_drop_rad_s`, `equilibrium_vterm_sag_V`:", "",
            md_table(step[["formulation", "start", "equilibrium_current_A", "equilibrium_speed_rad_s",
                           "equilibrium_speed_drop_rad_s", "equilibrium_vterm_sag_V"]]), "",
            "The first table's `final_current_A`, `speed_drop_rad_s` and `vterm_sag_V` are end-of-horizon values "
            f"(at `horizon_s` = {step['horizon_s'].iloc[0]:g} s): the electrochemical mode is still running, so "
            f"the end-of-horizon speed drop is {100 * (1 - step['speed_drop_rad_s'].iloc[0] / step['equilibrium_speed_drop_rad_s'].iloc[0]):.0f} % "
            "short of the equilibrium drop. `settling_time_2pct_s` and `overshoot_pct` are measured on `ia`. "
            "The figures use the start marked `shown_in_figures` in `tables/step_load.csv`.", "",
            "![step load](figures/step_load.png)", "", "![SOC](figures/soc.png)", ""]


STUDY = registry.Study(
    name="step_load", order=40, category="Step load", reads=("step_load",),
    outputs={
        "table": registry.table("tables/step_load.csv", "step_load_table", golden=True,
                                columns=["initial_current_A", "peak_current_A", "final_current_A", "overshoot_pct",
                                         "settling_time_2pct_s", "speed_drop_rad_s", "vterm_sag_V", "vc_change_V",
                                         "soc_change"]),
        "fig": registry.figure("figures/step_load.png", "step_load"),
        "soc": registry.figure("figures/soc.png", "soc"),
        "mcap": registry.log("logs/step_load.mcap"),
        "rrd": registry.log("logs/step_load.rrd"),
    },
    report=report_section,
)

STARTS = ("equilibrium", "paper")


def check_settings(s: dict) -> None:
    """The cross-field rules of ``studies.step_load`` (``STUDY.check``, at pipeline start): the step
    inside both horizons, both time grids (:func:`studies.settings.check_time_grid`), ``dt_s``
    below the step time so the pre-step state is sampled."""
    for horizon_key in ("horizon_s", "soc_horizon_s"):
        if not s["t_step_s"] < s[horizon_key]:
            raise ConfigError("studies.step_load.t_step_s", s["t_step_s"],
                              f"the load step must happen inside the horizon (< studies.step_load.{horizon_key} = {s[horizon_key]})")
    check_time_grid("step_load", s, "horizon_s", "dt_s")
    check_time_grid("step_load", s, "soc_horizon_s", "soc_dt_s")
    if not s["dt_s"] < s["t_step_s"]:
        raise ConfigError("studies.step_load.dt_s", s["dt_s"], "must be smaller than t_step_s so the pre-step state is sampled")


def compute(p: model.Parameters, s: dict) -> tuple[pd.DataFrame, dict]:
    """Metrics table and the simulations by ``(formulation, start)``."""
    rows, sims = [], {}
    for formulation in model.FORMULATIONS:
        for start in STARTS:
            sim = step_simulation(p, formulation, s, start=start)
            sims[(formulation, start)] = sim
            rows.append({"model": MODEL_NAMES[formulation], "formulation": formulation, "start": start,
                         "shown_in_figures": start == s["start"], "T_load_before_Nm": s["T_load_before_Nm"],
                         "T_load_after_Nm": s["T_load_step_Nm"], "t_step_s": s["t_step_s"],
                         "horizon_s": s["horizon_s"], **step_metrics(sim, s["t_step_s"])})
    return pd.DataFrame(rows), sims


def figure_states(sims: dict, s: dict, title: str):
    """Fig. 10: the four states (and Vterm) after the load step, both formulations."""
    # a fixed layout (that of the constrained layout at the paper's values): one draw in savefig, not two
    fig, axes = new_figure(5, 1, size=(8, 10), layout=None, sharex=True)
    fig.subplots_adjust(left=0.132, right=0.99, bottom=0.047, top=0.975, hspace=0.08)
    signals = [("ia", "ia [A]"), ("wm", "wm [rad/s]"), ("Vterm", "Vterm [V]"), ("Vc", "Vc [V]"), ("SOC", "SOC [-]")]
    for formulation, style in (("paper", "-"), ("thevenin", "--")):
        sim = sims[(formulation, s["start"])]
        k0 = int(np.searchsorted(sim.t, s["t_step_s"]))
        for ax, (name, label) in zip(axes[:, 0], signals):
            y = sim[name] - sim[name][k0] if name == "Vc" else sim[name]   # Vc: change from the step
            ax.plot(sim.t, y, style, label=FORMULATION_LABEL[formulation], lw=1.2)
            ax.set_ylabel(label)
    for ax in axes[:, 0]:
        ax.axvline(s["t_step_s"], color="k", ls=":", lw=0.8)
        ax.grid(True, alpha=0.3)
    axes[3, 0].set_ylabel("Vc - Vc(t_step) [V]\n(paper: node voltage;\nThevenin: RC-pair voltage)", fontsize=8)
    axes[0, 0].legend(fontsize=8)
    axes[0, 0].set_title(title)
    axes[-1, 0].set_xlabel("t [s]")
    return fig


def figure_soc(sim, s: dict):
    """Fig. 11: SOC, ia and Vc over the long horizon."""
    fig, axes = new_figure(3, 1, size=(8, 7), layout=None, sharex=True)    # fixed layout, as figure_states
    fig.subplots_adjust(left=0.095, right=0.99, bottom=0.067, top=0.964, hspace=0.07)
    for ax, (name, label) in zip(axes[:, 0], [("SOC", "SOC [-]"), ("ia", "ia [A]"), ("Vc", "Vc [V]")]):
        ax.plot(sim.t, sim[name], lw=1.2)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.axvline(s["t_step_s"], color="k", ls=":", lw=0.8)
    axes[0, 0].set_title(f"SOC under a {s['T_load_step_Nm']:g} N m load step over {s['soc_horizon_s']:g} s "
                         f"(paper formulation, {s['start']} start)")
    axes[-1, 0].set_xlabel("t [s]")
    return fig


def main(config: dict, outputs: dict, config_text: str | None = None) -> None:
    p = model.Parameters.from_config(config)
    s = dict(STUDY.settings(config))
    df, sims = compute(p, s)
    write_csv(df, outputs["table"])
    save_figure(figure_states(sims, s, f"Step load {s['T_load_before_Nm']:g} -> {s['T_load_step_Nm']:g} N m "
                                       f"at t = {s['t_step_s']:g} s ({s['start']} start)"), outputs["fig"])
    save_figure(figure_soc(step_simulation(p, "paper", s, long=True), s), outputs["soc"])
    write_study_logs(sims[("paper", s["start"])], p, "paper", "step_load", outputs["mcap"], outputs["rrd"], s,
                     config_text)


if __name__ == "__main__":  # python -m studies.step_load --help
    from studies import cli

    raise SystemExit(cli.main(STUDY))
