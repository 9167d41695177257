"""Study 6, frequency response and bandwidth (paper Section 6.3): ``Voc -> wm`` and ``T_load -> wm``.

For the unified model in both formulations and the drivetrain-only model.  Bandwidth is the -3 dB
frequency relative to the exact DC gain of each channel (:func:`model.bandwidth`; the level is
:data:`model.analysis.frequency.BANDWIDTH_LEVEL` = 1/sqrt(2), the figure marks it with
:data:`model.analysis.frequency.BANDWIDTH_DB`; python-control's own ``bandwidth()`` returns ``inf`` here
because of the SOC integrator).

Reading the numbers: ``unified`` (paper formulation) puts ``Voc`` behind the ``Rth Cth`` low-pass,
so its ``Voc -> wm`` bandwidth is ~``1/(Rth Cth)``; ``unified_thevenin`` (series circuit) is the
drivetrain loaded by ``Rs`` (and the RC pair, which barely matters); ``drivetrain_only`` is the
drivetrain on an ideal source.  ``Voc`` is the battery's open-circuit voltage, not a control
input, so none of these is a control bandwidth: they say how fast ``wm`` follows a change of the
battery's EMF.
Outputs: ``tables/bode.csv``, ``tables/bandwidth.csv``, ``figures/bode.png``.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

import model
from model.analysis.frequency import BANDWIDTH_DB
from studies import registry
from studies.output import new_figure, save_figure, write_csv
from studies.output.markdown import md_table
from studies.settings import ConfigError


def report_section(t: dict, ctx: dict) -> list[str]:
    st = ctx["paper"]["statements"]
    return ["## Bode plot and bandwidth (Section 6.3)", "", f"Paper: \"{st['bandwidth']}\".", "",
            md_table(t["bandwidth"]), "",
            "`unified`: `Voc` enters behind the `Rth Cth` low-pass (paper formulation); `unified_thevenin`: the "
            "drivetrain loaded by `Rs` (series circuit); `drivetrain_only`: the drivetrain on an ideal source. `Voc` "
            "is the battery's open-circuit voltage, not a control input, so none of these is a control bandwidth.", "",
            "![bode](figures/bode.png)", ""]


STUDY = registry.Study(
    name="bode", order=60, category="Bode and bandwidth", reads=("bode",),
    outputs={
        "bode": registry.table("tables/bode.csv", "bode_table",
                               columns=["model", "omega_rad_s", "magnitude_db", "phase_deg"]),
        "bandwidth": registry.table("tables/bandwidth.csv", "bandwidth", golden=True,
                                    columns=["model", "input", "output", "dc_gain", "bandwidth_rad_s",
                                             "bandwidth_hz"]),
        "fig": registry.figure("figures/bode.png", "bode"),
    },
    report=report_section,
)

CHANNELS = (("Voc", "wm"), ("T_load", "wm"))


def check_settings(s: dict) -> None:
    """The rule of ``studies.bode`` (``STUDY.check``): the frequency grid increases."""
    if not s["omega_min_rad_s"] < s["omega_max_rad_s"]:
        raise ConfigError("studies.bode.omega_max_rad_s", s["omega_max_rad_s"],
                          f"the frequency grid must increase (> omega_min_rad_s = {s['omega_min_rad_s']})")


def systems(p: model.Parameters) -> dict:
    return {"unified": model.unified(p, "paper"), "unified_thevenin": model.unified(p, "thevenin"),
            "drivetrain_only": model.drivetrain_only(p)}


def omega_grid(s: dict) -> np.ndarray:
    return np.logspace(np.log10(s["omega_min_rad_s"]), np.log10(s["omega_max_rad_s"]), int(s["points"]))


def compute(p: model.Parameters, s: dict) -> tuple[pd.DataFrame, pd.DataFrame]:
    omega = omega_grid(s)
    bode, bw = [], []
    for name, sys in systems(p).items():
        for u, y in CHANNELS:
            fr = model.frequency_response(sys, u, y, omega)
            fr.insert(0, "output", y)
            fr.insert(0, "input", u)
            fr.insert(0, "model", name)
            bode.append(fr[["model", "input", "output", "omega_rad_s", "magnitude_db", "phase_deg"]])
            w = model.bandwidth(sys, u, y)
            bw.append({"model": name, "input": u, "output": y, "dc_gain": model.dc_gain(sys, u, y),
                       "dc_gain_unit": f"({model.core.statespace.SIGNAL_UNITS[y]})/({model.core.statespace.SIGNAL_UNITS[u]})",
                       "bandwidth_rad_s": w, "bandwidth_hz": w / (2 * np.pi)})
    return pd.concat(bode, ignore_index=True), pd.DataFrame(bw)


def figure(bode: pd.DataFrame, bw: pd.DataFrame):
    # a fixed layout (that of the constrained layout at the paper's values): one draw in savefig, not two
    fig, axes = new_figure(2, 2, size=(12, 7), layout=None, sharex=True)
    fig.subplots_adjust(left=0.062, right=0.995, bottom=0.072, top=0.964, hspace=0.045, wspace=0.14)
    styles = {"unified": ("C0", "-"), "unified_thevenin": ("C3", "--"), "drivetrain_only": ("C1", ":")}
    for col, (u, y) in enumerate(CHANNELS):
        for name, (color, ls) in styles.items():
            g = bode[(bode["model"] == name) & (bode["input"] == u)]
            b = bw[(bw["model"] == name) & (bw["input"] == u)].iloc[0]
            axes[0, col].semilogx(g["omega_rad_s"], g["magnitude_db"], color=color, ls=ls,
                                  label=f"{name}: bandwidth {b['bandwidth_rad_s']:.4g} rad/s")
            axes[1, col].semilogx(g["omega_rad_s"], g["phase_deg"], color=color, ls=ls)
            if np.isfinite(b["bandwidth_rad_s"]):
                level = 20 * np.log10(abs(b["dc_gain"])) + BANDWIDTH_DB   # the one -3 dB convention
                axes[0, col].plot([b["bandwidth_rad_s"]], [level], "o", color=color, ms=7, mfc="none")
                axes[0, col].axvline(b["bandwidth_rad_s"], color=color, ls=ls, lw=0.6)
        axes[0, col].set_title(f"{u} -> {y}")
        axes[0, col].set_ylabel(f"|G| [dB re 1 ({model.core.statespace.SIGNAL_UNITS[y]})/({model.core.statespace.SIGNAL_UNITS[u]})]")
        axes[1, col].set_ylabel("phase [deg]")
        axes[1, col].set_xlabel("omega [rad/s]")
        axes[0, col].legend(fontsize=7, loc="lower left")
        for ax in axes[:, col]:
            ax.grid(True, which="both", alpha=0.3)
    return fig


def main(config: dict, outputs: dict, config_text: str | None = None) -> None:
    p = model.Parameters.from_config(config)
    bode, bw = compute(p, STUDY.settings(config))
    write_csv(bode, outputs["bode"])
    write_csv(bw, outputs["bandwidth"])
    save_figure(figure(bode, bw), outputs["fig"])


if __name__ == "__main__":  # python -m studies.bode --help
    from studies import cli

    raise SystemExit(cli.main(STUDY))
