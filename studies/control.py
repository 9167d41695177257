"""Closed-loop speed control (beyond the paper, issue 13): two controllers, each designed on the
drivetrain-only model and on the unified model with the battery, each evaluated on both.

Model: :mod:`model.control` (battery or ideal DC link -> inverter with its voltage limit ->
drivetrain; the duty rule; the cascaded PI and the LQR with integral action, their design rules).
Method and judgement calls: ``docs/control.md``.

``tables/control.csv``: one row per design (``pi``, ``lqr``) x designed-on x evaluated-on
(``drivetrain_only``, ``unified``) x duty rule (``nominal``: ``duty = Va_cmd / Voc``;
``measured``: ``duty = Va_cmd / Vf``, the filtered DC-link voltage), at the operating point
``(wm_ref_rad_s, T_load_Nm)``:

- closed-loop poles of the linearised loop (:func:`model.control.analyse`): ``stable``,
  ``slowest_decay_1_s`` (over every dynamic pole: on the unified plant the battery's RC pole),
  ``slowest_drive_decay_1_s`` (over the poles whose battery participation is below one half),
  ``min_damping_ratio``, ``poles`` (all, as text);
- loop at the plant input (the duty cycle) by ``control.stability_margins``:
  ``phase_crossings`` (of -180 deg), ``gain_margin`` (factor; ``< 1`` a gain reduction; blank =
  infinite: no phase crossing),
  ``gain_margin_db`` (``|20 log10 gain_margin|``, the size whatever the direction), ``phase_margin_deg``, ``gain_crossover_rad_s``, ``delay_margin_s``,
  ``stability_margin`` (``min |1 + L|``); ``gain_margin_signed_db`` (added after ``poles``: ``20 log10
  gain_margin`` with its sign, ``> 0`` a gain-increase, ``< 0`` a gain-reduction margin; blank as ``gain_margin``);
- ``speed_error_per_load_rad_s_per_Nm`` the closed loop's DC gain ``T_load -> wm`` (0: integral action);
- step-load rejection, ``T_load -> T_load + T_load_step_Nm`` at ``t_step_s``, on the linearised closed
  loop (exact): ``speed_dip_rad_s``, ``recovered`` and ``recovery_time_2pct_s`` (``|wm - wm_ref|`` back
  within 2 % of the dip for good; blank when not by the end of the horizon), ``peak_current_A``, ``vterm_sag_V``, ``max_duty``.

``tables/control_saturation.csv``: designed on the drivetrain-only model, evaluated on the unified
plant (nominal duty rule), the nonlinear loop with the inverter's limit acting, under a load pulse
``T_load_Nm -> saturation.T_load_Nm`` from ``t_step_s`` to ``saturation.t_release_s`` at
``saturation.wm_ref_rad_s`` (beyond what the DC link can drive at that speed), with and without
back-calculation anti-windup: dip, overshoot and recovery after the release, time at the voltage
limit, ``max_va_over_vterm`` (<= 1), peak current.

Figures: ``figures/control_step.png`` (the load step, every designed-on/evaluated-on pair, nominal
rule), ``figures/control_saturation.png`` (the pulse, anti-windup on and off),
``figures/control_loop.png`` (Bode plot of the loop at the plant input of the designs on the
drivetrain-only model, on both plants).  Logs:
``logs/control_step.{mcap,rrd}`` (the PI designed on the drivetrain-only model on the unified plant,
nominal rule: the linearised loop's load step in absolute values) and
``logs/control_saturation.{mcap,rrd}`` (the nonlinear PI run with anti-windup).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

import model
from model import control as mc
from studies import registry
from studies.output import new_figure, save_figure, write_csv
from studies.output.markdown import md_table

TABLE_COLUMNS = ["design", "designed_on", "evaluated_on", "duty_rule", "wm_ref_rad_s", "T_load_Nm", "stable",
                 "slowest_decay_1_s", "slowest_drive_decay_1_s", "min_damping_ratio", "phase_crossings", "gain_margin", "gain_margin_db",
                 "phase_margin_deg", "gain_crossover_rad_s", "delay_margin_s", "stability_margin",
                 "speed_error_per_load_rad_s_per_Nm", "T_load_step_Nm", "speed_dip_rad_s", "recovered", "recovery_time_2pct_s",
                 "peak_current_A", "vterm_sag_V", "max_duty", "poles", "gain_margin_signed_db"]
SATURATION_COLUMNS = ["design", "designed_on", "evaluated_on", "duty_rule", "anti_windup", "wm_ref_rad_s",
                      "T_load_before_Nm", "T_load_pulse_Nm", "t_step_s", "t_release_s", "speed_dip_rad_s",
                      "overshoot_rad_s", "recovered", "recovery_time_2pct_s", "time_at_voltage_limit_s", "max_va_over_vterm",
                      "peak_current_A"]
#: the logged and plotted step run (design, designed on, evaluated on, rule)
LOGGED = ("pi", "drivetrain_only", "unified", "nominal")


def _no_phase_crossing(df):
    """Blank rule: the gain margin is infinite (the phase never crosses -180 deg), written as a blank."""
    return df["phase_crossings"] == 0


def _not_recovered(df):
    """Blank rule: the speed is not back in its band by the end of the horizon."""
    return ~df["recovered"].astype(bool)


def report_section(t: dict, ctx: dict) -> list[str]:
    c, s = t["control"], t["control_saturation"]
    cols = ["design", "designed_on", "evaluated_on", "duty_rule", "slowest_drive_decay_1_s", "gain_margin_signed_db",
            "phase_margin_deg", "delay_margin_s", "stability_margin", "speed_dip_rad_s", "recovery_time_2pct_s",
            "peak_current_A", "vterm_sag_V"]
    return ["## Closed-loop speed control (beyond the paper)", "",
            "A cascaded PI and an LQR with integral action, each designed on the drivetrain-only model (ideal DC "
            "link) and on the unified model (battery -> inverter -> drivetrain), each evaluated on both; margins at "
            "the plant input (the duty cycle), `control.stability_margins`; the load step on the linearised loop "
            "(`model.control`, method in `docs/control.md`). `gain_margin_signed_db` is `20 log10` of the gain "
            "margin with its sign: positive, the loop gain may rise by that much; negative, a gain *reduction* by "
            "that much destabilises it; blank: infinite (no phase crossover).",
            "", md_table(c[cols]), "",
            "Saturation: a load pulse beyond what the DC link can drive, with and without back-calculation "
            "anti-windup (nonlinear loop, the inverter's voltage limit acting):", "",
            md_table(s[["design", "anti_windup", "speed_dip_rad_s", "overshoot_rad_s", "recovered", "recovery_time_2pct_s",
                        "time_at_voltage_limit_s", "max_va_over_vterm"]]), "",
            "![control step](figures/control_step.png)", "", "![saturation](figures/control_saturation.png)", "",
            "![loop](figures/control_loop.png)", ""]


STUDY = registry.Study(
    name="control", order=120, category="Closed-loop control", reads=("control",),
    outputs={
        "table": registry.table("tables/control.csv", "control_table", columns=TABLE_COLUMNS,
                                blanks={"gain_margin": _no_phase_crossing, "gain_margin_db": _no_phase_crossing,
                                        "gain_margin_signed_db": _no_phase_crossing,
                                        "recovery_time_2pct_s": _not_recovered}),
        "saturation": registry.table("tables/control_saturation.csv", "control_saturation_table",
                                     columns=SATURATION_COLUMNS, blanks={"recovery_time_2pct_s": _not_recovered}),
        "fig": registry.figure("figures/control_step.png", "control_step"),
        "fig_saturation": registry.figure("figures/control_saturation.png", "control_saturation"),
        "fig_loop": registry.figure("figures/control_loop.png", "control_loop"),
        "mcap": registry.log("logs/control_step.mcap"),
        "rrd": registry.log("logs/control_step.rrd"),
        "mcap_saturation": registry.log("logs/control_saturation.mcap"),
        "rrd_saturation": registry.log("logs/control_saturation.rrd"),
    },
    report=report_section,
)


def check_settings(s: dict) -> None:
    """The cross-field rules of ``studies.control`` (ranges are in ``config/schema.yaml``): the step
    inside the horizon, the release after the step and inside the saturation horizon, ``dt`` below
    the step time.  Run at pipeline start (``STUDY.check``, from :func:`studies.settings.check_config`)
    and again by :func:`compute`."""
    from studies.settings import ConfigError

    s = mc.with_defaults(s)
    if not s["dt_s"] < s["t_step_s"] < s["horizon_s"]:
        raise ConfigError("studies.control.t_step_s", s["t_step_s"],
                          f"must lie in (dt_s = {s['dt_s']}, horizon_s = {s['horizon_s']}) so the pre-step state is "
                          "sampled and the step happens inside the horizon")
    sat = s["saturation"]
    if not sat["dt_s"] < s["t_step_s"]:
        raise ConfigError("studies.control.saturation.dt_s", sat["dt_s"],
                          f"must be smaller than t_step_s = {s['t_step_s']} so the pre-step state is sampled")
    if not s["t_step_s"] < sat["t_release_s"] < sat["horizon_s"]:
        raise ConfigError("studies.control.saturation.t_release_s", sat["t_release_s"],
                          f"must lie in (t_step_s = {s['t_step_s']}, saturation.horizon_s = {sat['horizon_s']})")


def check_operating_points(p: model.Parameters, s: dict) -> None:
    """The rules that need the parameters (so :func:`check_settings` cannot run them): the drive holds
    ``wm_ref_rad_s`` and ``saturation.wm_ref_rad_s`` under ``T_load_Nm`` on both plants
    (:func:`model.control.operating_point`: duty within the inverter's limit, power within the
    battery's).  Run by :func:`compute` before anything is computed or written."""
    from studies.settings import ConfigError

    s = mc.with_defaults(s)
    sat = s["saturation"]
    for key, w in (("studies.control.wm_ref_rad_s", s["wm_ref_rad_s"]),
                   ("studies.control.saturation.wm_ref_rad_s", sat["wm_ref_rad_s"])):
        for plant in mc.PLANTS:
            try:
                mc.operating_point(p, plant, w, s["T_load_Nm"], s["formulation"])
            except ValueError as e:
                raise ConfigError(key, w, f"the drive must hold this speed under studies.control.T_load_Nm = "
                                          f"{s['T_load_Nm']} N m on the {plant} plant; {e}") from None


def compute(p: model.Parameters, settings: dict) -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    """``(control table, saturation table, runs)``; ``runs`` holds the step simulations by
    ``(design, designed_on, evaluated_on, rule)`` and the saturation runs by ``("saturation", design,
    anti_windup)``."""
    s = mc.with_defaults(settings)
    check_settings(s)
    check_operating_points(p, s)
    w0, T0, f = s["wm_ref_rad_s"], s["T_load_Nm"], s["formulation"]
    rows, runs = [], {}
    for kind in mc.DESIGNS:
        for on in mc.PLANTS:
            for rule in mc.DUTY_RULES:
                d = mc.design(kind, p, on, rule, w0, T0, f, s)
                for ev in mc.PLANTS:
                    a = mc.analyse(p, d, ev, w0, T0)
                    runs[("loop", kind, on, ev, rule)] = a.loop
                    sim = mc.linear_step(a, s["T_load_step_Nm"], s["t_step_s"], s["horizon_s"], s["dt_s"])
                    runs[(kind, on, ev, rule)] = sim
                    m = a.margins
                    rows.append({"design": kind, "designed_on": on, "evaluated_on": ev, "duty_rule": rule,
                                 "wm_ref_rad_s": w0, "T_load_Nm": T0, "stable": a.stable,
                                 "slowest_decay_1_s": a.slowest_decay, "slowest_drive_decay_1_s": a.slowest_drive_decay,
                                 "min_damping_ratio": a.min_damping, "phase_crossings": m["phase_crossings"],
                                 "gain_margin": m["gain_margin"] if math.isfinite(m["gain_margin_db"]) else math.nan,
                                 "gain_margin_db": m["gain_margin_db"] if math.isfinite(m["gain_margin_db"]) else math.nan,
                                 "gain_margin_signed_db": (m["gain_margin_signed_db"] if math.isfinite(m["gain_margin_db"])
                                                           else math.nan),
                                 "phase_margin_deg": m["phase_margin_deg"], "gain_crossover_rad_s": m["gain_crossover_rad_s"],
                                 "delay_margin_s": m["delay_margin_s"], "stability_margin": m["stability_margin"],
                                 "speed_error_per_load_rad_s_per_Nm": a.speed_error_per_load + 0.0,
                                 "T_load_step_Nm": s["T_load_step_Nm"],
                                 **mc.rejection_metrics(sim, w0, s["t_step_s"]),
                                 "poles": " ".join(f"{z.real:.6g}{z.imag:+.6g}j" for z in sorted(a.poles, key=lambda z: (z.real, z.imag)))})
    table = pd.DataFrame(rows, columns=TABLE_COLUMNS)
    sat = s["saturation"]
    srows = []
    for kind in mc.DESIGNS:
        d = mc.design(kind, p, "drivetrain_only", "nominal", w0, T0, f, s)
        for aw in (True, False):
            sim = mc.load_pulse(p, d, "unified", sat["wm_ref_rad_s"], T0, sat["T_load_Nm"], s["t_step_s"],
                                sat["t_release_s"], sat["horizon_s"], sat["dt_s"], anti_windup=aw, rtol=sat["rtol"])
            runs[("saturation", kind, aw)] = sim
            srows.append({"design": kind, "designed_on": "drivetrain_only", "evaluated_on": "unified",
                          "duty_rule": "nominal", "anti_windup": aw, "wm_ref_rad_s": sat["wm_ref_rad_s"],
                          "T_load_before_Nm": T0, "T_load_pulse_Nm": sat["T_load_Nm"], "t_step_s": s["t_step_s"],
                          "t_release_s": sat["t_release_s"],
                          **{k: v for k, v in mc.saturation_metrics(sim, sat["wm_ref_rad_s"], s["t_step_s"],
                                                                   sat["t_release_s"]).items()}})
    return table, pd.DataFrame(srows, columns=SATURATION_COLUMNS), runs


LABEL = {"drivetrain_only": "drivetrain-only", "unified": "unified"}


def figure_step(runs: dict, s: dict):
    """The load step: wm, ia, Vterm for every designed-on / evaluated-on pair (nominal rule), per design."""
    fig, axes = new_figure(3, 2, size=(11, 8), layout=None, sharex=True)
    fig.subplots_adjust(left=0.08, right=0.99, bottom=0.07, top=0.93, hspace=0.1, wspace=0.22)
    styles = {("drivetrain_only", "drivetrain_only"): "C0-", ("drivetrain_only", "unified"): "C0--",
              ("unified", "drivetrain_only"): "C1-", ("unified", "unified"): "C1--"}
    for j, kind in enumerate(mc.DESIGNS):
        for (on, ev), style in styles.items():
            sim = runs[(kind, on, ev, "nominal")]
            for i, name in enumerate(("wm", "ia", "Vterm")):
                axes[i, j].plot(sim.t, sim[name], style, lw=1.1, label=f"designed on {LABEL[on]}, on {LABEL[ev]}")
        axes[0, j].set_title(f"{kind.upper()}: T_load {s['T_load_Nm']:g} -> {s['T_load_Nm'] + s['T_load_step_Nm']:g} N m")
        _label_column(axes[:, j], ("wm [rad/s]", "ia [A]", "Vterm [V]"))
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Closed-loop load step (linearised loop, nominal duty rule Va_cmd / Voc)")
    return fig


def _label_column(column, ylabels) -> None:
    """A column of time-series axes: y labels top to bottom, grids, time on the bottom one."""
    for ax, lab in zip(column, ylabels):
        ax.set_ylabel(lab)
        ax.grid(True, alpha=0.3)
    column[-1].set_xlabel("t [s]")


def figure_saturation(runs: dict, s: dict):
    """The load pulse beyond the voltage limit, anti-windup on and off: wm, duty, ia, per design."""
    fig, axes = new_figure(3, 2, size=(11, 8), layout=None, sharex=True)
    fig.subplots_adjust(left=0.08, right=0.99, bottom=0.07, top=0.93, hspace=0.1, wspace=0.22)
    sat = s["saturation"]
    for j, kind in enumerate(mc.DESIGNS):
        for aw, style in ((True, "C2-"), (False, "C3--")):
            sim = runs[("saturation", kind, aw)]
            axes[0, j].plot(sim.t, sim["wm"], style, lw=1.1, label=f"anti-windup {'on' if aw else 'off'}")
            axes[1, j].plot(sim.t, sim["duty"], style, lw=1.1)
            axes[2, j].plot(sim.t, sim["ia"], style, lw=1.1)
        axes[0, j].axhline(sat["wm_ref_rad_s"], color="k", lw=0.6, ls=":")
        axes[0, j].set_title(f"{kind.upper()}: pulse {s['T_load_Nm']:g} -> {sat['T_load_Nm']:g} N m, "
                             f"{s['t_step_s']:g}-{sat['t_release_s']:g} s")
        _label_column(axes[:, j], ("wm [rad/s]", "duty = Va / Vterm [-]", "ia [A]"))
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("Voltage-limit saturation (nonlinear loop, designed on drivetrain-only, on the unified plant)")
    return fig


def figure_loop(runs: dict, s: dict):
    """Bode plot of the loop at the plant input, L(jw), of the PI and the LQR designed on the drivetrain-only
    model, evaluated on both models, both duty rules (the margins of the table and of claim 6.4.5-d)."""
    fig, axes = new_figure(2, 2, size=(11, 7), layout=None, sharex=True)
    fig.subplots_adjust(left=0.08, right=0.99, bottom=0.08, top=0.92, hspace=0.08, wspace=0.22)
    styles = {("drivetrain_only", "nominal"): "k-", ("unified", "nominal"): "C0--", ("unified", "measured"): "C3:"}
    for j, kind in enumerate(mc.DESIGNS):
        for (ev, rule), style in styles.items():
            L = runs[("loop", kind, "drivetrain_only", ev, rule)]
            w = np.logspace(-2, 5, 700)
            Lw = mc.loop_response(L, w)
            label = "on drivetrain-only" if ev == "drivetrain_only" else f"on unified, {rule} rule"
            axes[0, j].semilogx(w, 20 * np.log10(np.abs(Lw)), style, lw=1.1, label=label)
            axes[1, j].semilogx(w, np.degrees(np.unwrap(np.angle(Lw))), style, lw=1.1)
        axes[0, j].axhline(0, color="grey", lw=0.6)
        axes[1, j].axhline(-180, color="grey", lw=0.6)
        axes[0, j].set_title(f"{kind.upper()}, designed on the drivetrain-only model")
        axes[0, j].set_ylabel("|L| [dB]")
        axes[1, j].set_ylabel("arg L [deg]")
        axes[1, j].set_xlabel("omega [rad/s]")
        for i in range(2):
            axes[i, j].grid(True, alpha=0.3)
            axes[i, j].minorticks_off()                 # log-axis minor ticks are most of the drawing time
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"Loop transfer function at wm_ref = {s['wm_ref_rad_s']:g} rad/s, T_load = {s['T_load_Nm']:g} N m")
    return fig


def _plain(sim: model.Simulation) -> model.Simulation:
    return model.Simulation(t=sim.t, u=sim.u, x=sim.x, y=sim.y, inputs=sim.inputs, states=sim.states,
                            outputs=sim.outputs, meta=dict(sim.meta), system=None)


def main(config: dict, outputs: dict, config_text: str | None = None) -> None:
    from studies.output.logs import write_logs

    p = model.Parameters.from_config(config)
    s = mc.with_defaults(STUDY.settings(config))
    table, sat, runs = compute(p, s)
    write_csv(table, outputs["table"])
    write_csv(sat, outputs["saturation"])
    save_figure(figure_step(runs, s), outputs["fig"])
    save_figure(figure_saturation(runs, s), outputs["fig_saturation"])
    save_figure(figure_loop(runs, s), outputs["fig_loop"])
    logged = {"design": LOGGED[0], "designed_on": LOGGED[1], "evaluated_on": LOGGED[2], "duty_rule": LOGGED[3]}
    write_logs(_plain(runs[LOGGED]), p, None, "control_step", outputs["mcap"], outputs["rrd"],
               settings={**s, **logged, "simulation": "linearised closed loop, absolute values"},
               config_text=config_text)
    write_logs(_plain(runs[("saturation", "pi", True)]), p, None, "control_saturation", outputs["mcap_saturation"],
               outputs["rrd_saturation"],
               settings={**s, **logged, "evaluated_on": "unified", "anti_windup": True,
                         "simulation": "nonlinear closed loop (model.control.closed_loop), Radau"},
               config_text=config_text)


if __name__ == "__main__":  # python -m studies.control --help
    from studies import cli

    raise SystemExit(cli.main(STUDY))
