"""Study 3, pole migration over battery parameters (paper Section 6.4.3, Fig. 6).

One sweep per battery element, every other parameter at its configured value:
``Cth`` (the paper's values), ``Rth`` and the series resistance ``Rs`` (battery impedance).
The poles do not depend on the formulation (the two unified A matrices are similar), so the
paper's is used.  ``drivetrain_damping_ratio`` (same on every row of one parameter value) is the
damping ratio of the drivetrain pair's second-order factor, which, unlike the per-pole damping
ratio (1 for any real pole), shows how far apart two real poles are.  Output: ``tables/pole_migration.csv`` (tidy: one row per pole per value),
``figures/pole_migration.png``.  Model functions: :func:`model.unified`, :func:`model.modes`.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.ticker import NullFormatter

import model
from model.modes import drivetrain_damping_ratio
from studies import registry
from studies.common import MODE_BLANKS
from studies.output import new_figure, save_figure, write_csv
from studies.output.markdown import md_table


def report_section(t: dict, ctx: dict) -> list[str]:
    st = ctx["paper"]["statements"]
    pm = t["pole_migration"]
    summary = (pm[pm["mode"] != "energy (SOC)"].groupby(["parameter", "mode"])
               .agg(real_min=("real", "min"), real_max=("real", "max"), damping_min=("damping_ratio", "min"))
               .reset_index())
    return ["## 3. Pole migration (Section 6.4.3, Fig. 6)", "",
            f"Paper: \"{st['cth_migration']}\"; \"{st['impedance_damping']}\".", "",
            "Range of each mode's real part over each sweep (full table: `tables/pole_migration.csv`):", "",
            md_table(summary), "", "![pole migration](figures/pole_migration.png)", ""]


STUDY = registry.Study(
    name="pole_migration", order=30, category="3. Pole migration", reads=("pole_migration",),
    outputs={
        "table": registry.table("tables/pole_migration.csv", "pole_migration",
                                columns=["parameter", "value", "real", "imag", "damping_ratio", "mode"],
                                blanks=MODE_BLANKS),
        "fig": registry.figure("figures/pole_migration.png", "pole_migration"),
    },
    report=report_section,
)

#: config key under studies.pole_migration -> (parameter symbol, unit)
SWEEPS = {"Cth_F": ("Cth", "F"), "Rth_Ohm": ("Rth", "Ohm"), "Rs_Ohm": ("Rs", "Ohm")}
COLUMNS = ["parameter", "unit", "value", "real", "imag", "natural_freq_rad_s", "damping_ratio",
           "time_constant_s", "mode", "drivetrain_damping_ratio"]


def compute(p: model.Parameters, settings: dict) -> pd.DataFrame:
    frames = []
    for key, (symbol, unit) in SWEEPS.items():
        for value in settings[key]:
            sys = model.unified(p.replace(**{symbol: value}), "paper")
            m = model.modes(sys, "unified")
            m["drivetrain_damping_ratio"] = drivetrain_damping_ratio(sys)
            m.insert(0, "value", float(value))
            m.insert(0, "unit", unit)
            m.insert(0, "parameter", symbol)
            frames.append(m[COLUMNS])
    return pd.concat(frames, ignore_index=True)


def figure(df: pd.DataFrame, p: model.Parameters):
    params = list(dict.fromkeys(df["parameter"]))
    fig, axes = new_figure(3, len(params), size=(4.4 * len(params), 10.5))
    markers = {"electrical": "o", "electromechanical": "s", "electrochemical": "D", "energy (SOC)": "x"}
    for col, name in enumerate(params):
        g = df[df["parameter"] == name]
        nominal = getattr(p.battery, name)
        # top: root-locus style, colour = parameter value (log)
        ax = axes[0, col]
        norm_vals = np.log10(np.maximum(g["value"].to_numpy(), 1e-12))
        sc = None
        for mode, gm in g.groupby("mode", sort=False):
            c = norm_vals[g.index.get_indexer(gm.index)]
            sc = ax.scatter(gm["real"], gm["imag"], c=c, cmap="viridis", marker=markers.get(mode, "o"), s=40,
                            label=mode)
            ax.plot(gm["real"][gm["imag"] >= 0], gm["imag"][gm["imag"] >= 0], color="0.7", lw=0.7, zorder=0)
        ax.set_xscale("symlog", linthresh=1e-4)
        ax.set_title(f"poles vs {name} (colour: log10 {name})")
        ax.set_xlabel("real part [1/s] (symlog)")
        ax.set_ylabel("imaginary part [rad/s]")
        ax.grid(True, alpha=0.3)
        if sc is not None:
            fig.colorbar(sc, ax=ax, shrink=0.8)
        if col == 0:
            ax.legend(fontsize=7)
        # bottom: decay rate of every mode vs the parameter value
        ax = axes[1, col]
        for mode, gm in g[g["imag"] >= 0].groupby("mode", sort=False):
            if mode == "energy (SOC)":
                continue
            ax.plot(gm["value"], -gm["real"], marker=markers.get(mode, "o"), label=mode)
        ax.axvline(nominal, color="k", ls=":", lw=0.8, label="paper value")
        ax.set_xscale("symlog" if (g["value"] <= 0).any() else "log", **({"linthresh": 1e-2} if (g["value"] <= 0).any() else {}))
        ax.set_yscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(f"{name} [{g['unit'].iloc[0]}]")
        ax.set_ylabel("decay rate -Re(lambda) [1/s]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
        # third row: the drivetrain pair's damping ratio (the per-pole ratio is 1 for any real pole
        # and cannot show how far two real poles split); y from 0 so a flat line looks flat
        ax3 = axes[2, col]
        zeta = g.drop_duplicates("value")
        ax3.plot(zeta["value"], zeta["drivetrain_damping_ratio"], "k.-")
        ax3.axhline(1.0, color="0.5", lw=0.8, ls="--", label="1: complex pair below, two real poles above")
        ax3.axvline(nominal, color="k", ls=":", lw=0.8)
        ax3.set_xscale(ax.get_xscale(), **({"linthresh": 1e-2} if ax.get_xscale() == "symlog" else {}))
        ax3.xaxis.set_minor_formatter(NullFormatter())
        ax3.set_ylim(0, 1.15 * max(float(zeta["drivetrain_damping_ratio"].max()), 1.0))
        ax3.set_xlabel(f"{name} [{g['unit'].iloc[0]}]")
        ax3.set_ylabel("drivetrain pair damping ratio [-]")
        ax3.grid(True, which="both", alpha=0.3)
        ax3.legend(fontsize=7, loc="lower right")
    return fig


def main(config: dict, outputs: dict, config_text: str | None = None) -> None:
    p = model.Parameters.from_config(config)
    df = compute(p, STUDY.settings(config))
    write_csv(df, outputs["table"])
    save_figure(figure(df, p), outputs["fig"])


if __name__ == "__main__":  # python -m studies.pole_migration --help
    raise SystemExit(registry.cli(STUDY))
