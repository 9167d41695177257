"""Study 3, pole migration over battery parameters (paper Section 6.4.3, Fig. 6).

One sweep per battery element, every other parameter at its configured value:
``Cth`` (the paper's values), ``Rth`` and the series resistance ``Rs`` (battery impedance).
The poles do not depend on the formulation (the two unified A matrices are similar), so the
paper's is used.  ``drivetrain_damping_ratio`` (same on every row of one parameter value) is the
damping ratio of the drivetrain pair's second-order factor, which, unlike the per-pole damping
ratio (1 for any real pole), shows how far apart two real poles are.  Output: ``tables/pole_migration.csv`` (tidy: one row per pole per value),
``figures/pole_migration.png``.  Model functions: :func:`model.sweep_modes` (one batched call per
swept parameter: poles, participation factors and labels, the same code path as :func:`model.analysis.modes`),
:func:`model.analysis.modes.drivetrain_damping_ratio`.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.ticker import FixedLocator, NullFormatter

import model
from model.analysis.modes import drivetrain_damping_ratio
from studies import registry
from studies.common import MODE_BLANKS, with_units
from studies.output import new_figure, save_figure, write_csv
from studies.output.markdown import md_table
from studies.settings import ConfigError


def report_section(t: dict, ctx: dict) -> list[str]:
    st = ctx["paper"]["statements"]
    pm = t["pole_migration"]
    summary = (pm[pm["mode"] != "energy (SOC)"].groupby(["parameter", "mode"])
               .agg(real_min=("real", "min"), real_max=("real", "max"), damping_min=("damping_ratio", "min"))
               .reset_index())
    return ["## Pole migration (Section 6.4.3, Fig. 6)", "",
            f"Paper: \"{st['cth_migration']}\"; \"{st['impedance_damping']}\".", "",
            "Range of each mode's real part over each sweep (full table: `tables/pole_migration.csv`):", "",
            md_table(summary), "", "![pole migration](figures/pole_migration.png)", ""]


STUDY = registry.Study(
    name="pole_migration", order=30, category="Pole migration", reads=("pole_migration",),
    outputs={
        "table": registry.table("tables/pole_migration.csv", "pole_migration",
                                columns=["parameter", "value", "real", "imag", "real_1_s", "imag_rad_s", "damping_ratio",
                                         "mode"],
                                blanks=MODE_BLANKS),
        "fig": registry.figure("figures/pole_migration.png", "pole_migration"),
    },
    report=report_section,
)

#: config key under studies.pole_migration -> (parameter symbol, unit)
SWEEPS = {"Cth_F": ("Cth", "F"), "Rth_Ohm": ("Rth", "Ohm"), "Rs_Ohm": ("Rs", "Ohm")}
COLUMNS = ["parameter", "unit", "value", "real", "imag", "real_1_s", "imag_rad_s", "natural_freq_rad_s", "damping_ratio",
           "time_constant_s", "mode", "drivetrain_damping_ratio"]


def check_parameters(p: model.Parameters, s: dict) -> None:
    """The rules of ``studies.pole_migration`` that need the parameters (``STUDY.check``): every swept
    value a valid parameter beside the others of ``p`` (its physical rules), and distinct values."""
    for key, (symbol, _unit) in SWEEPS.items():
        values = s[key]
        for i, v in enumerate(values):
            try:
                p.replace(**{symbol: v})
            except model.ParameterError as e:
                raise ConfigError(f"studies.pole_migration.{key}[{i}]", v, e.rule) from None
        if len(set(values)) != len(values):
            raise ConfigError(f"studies.pole_migration.{key}", values, "values must be distinct")


def compute(p: model.Parameters, settings: dict) -> pd.DataFrame:
    """One :func:`model.sweep_modes` call per swept parameter (every other parameter from ``p``): the
    poles and labels of every value at once; the drivetrain pair per value from those rows
    (:func:`model.analysis.modes.drivetrain_damping_ratio` on one set's table: the same rule as for one system)."""
    frames = []
    for key, (symbol, unit) in SWEEPS.items():
        values = np.array([float(v) for v in settings[key]])
        m = with_units(model.sweep_modes({symbol: values}, "paper", base=p))
        zeta = {s: drivetrain_damping_ratio(None, g) for s, g in m.groupby("set", sort=False)}
        m["drivetrain_damping_ratio"] = m["set"].map(zeta).astype(float)
        m.insert(0, "value", values[m["set"].to_numpy()])
        m.insert(0, "unit", unit)
        m.insert(0, "parameter", symbol)
        frames.append(m[COLUMNS])
    return pd.concat(frames, ignore_index=True)


#: one colour and one marker per mode, in every panel (the sweeps change which modes exist, e.g.
#: Rs = 0 has no electrical pole, so colours are not left to the plotting order)
MODE_STYLE = {"electrical": ("C0", "o"), "electromechanical": ("C1", "s"), "electrochemical": ("C2", "D"),
              "energy (SOC)": ("C3", "X")}


def _value_axis(ax, values: np.ndarray) -> None:
    """x axis of a sweep: log, or symlog when the sweep includes 0, with every value inside the axes."""
    lo, hi = float(values.min()), float(values.max())
    if lo <= 0:
        linthresh = 1e-2
        ax.set_xscale("symlog", linthresh=linthresh)
        ax.set_xlim(-0.3 * linthresh, 1.6 * hi)
    else:
        ax.set_xscale("log")
        ax.set_xlim(lo / 1.4, hi * 1.4)
    ax.xaxis.set_minor_formatter(NullFormatter())


def _symlog_ticks(ax, lo: float) -> None:
    """Labelled ticks every second decade of the negative real axis down to ``-1e-2`` and at 0 (a
    label per decade, -10^2 ... -10^-4, overlapped on a 4.6-inch panel); the other decades as
    unlabelled minor ticks."""
    top = int(np.floor(np.log10(-lo))) if lo < 0 else 0
    major = [-(10.0 ** e) for e in range(top, -3, -2)] + [0.0]
    minor = [-(10.0 ** e) for e in range(top, -5, -1) if -(10.0 ** e) not in major]
    ax.xaxis.set_major_locator(FixedLocator(major))
    ax.xaxis.set_minor_locator(FixedLocator(minor))
    ax.xaxis.set_minor_formatter(NullFormatter())


def figure(df: pd.DataFrame, p: model.Parameters):
    """Three rows per swept parameter: the poles in the complex plane (face colour: the value,
    edge colour and marker: the mode), each mode's decay rate, the drivetrain pair's damping
    ratio.  Every top panel has the same symmetric imaginary range, from the largest |imag| of all
    sweeps (a sweep whose poles are all real shows them on the real axis of that range, noted in
    the panel, instead of an empty axis of arbitrary scale)."""
    params = list(dict.fromkeys(df["parameter"]))
    # a fixed layout (no layout engine): savefig then draws the 9 panels once instead of twice
    fig, axes = new_figure(3, len(params), size=(4.6 * len(params), 10.5), layout=None)
    fig.subplots_adjust(left=0.055, right=0.975, bottom=0.05, top=0.975, wspace=0.3, hspace=0.22)
    modes = [m for m in MODE_STYLE if m in set(df["mode"])] + sorted(set(df["mode"]) - set(MODE_STYLE))
    style = {m: MODE_STYLE.get(m, ("k", "o")) for m in modes}
    imag_max = float(df["imag"].abs().max())
    imag_lim = 1.25 * imag_max if imag_max > 0 else 1.0
    for col, name in enumerate(params):
        g = df[df["parameter"] == name]
        unit = g["unit"].iloc[0]
        nominal = getattr(p.battery, name)
        values = g["value"].to_numpy()
        # top: root-locus style, face colour = parameter value (log), edge colour + marker = mode
        ax = axes[0, col]
        positive = values[values > 0]
        floor = float(positive.min()) / 10 if positive.size else 1e-12
        cvals = np.log10(np.maximum(values, floor))
        vmin, vmax = float(cvals.min()), float(cvals.max())
        sc = None
        for mode in modes:
            gm = g[g["mode"] == mode]
            if gm.empty:
                continue
            color, marker = style[mode]
            sc = ax.scatter(gm["real"], gm["imag"], c=cvals[g.index.get_indexer(gm.index)], cmap="viridis",
                            vmin=vmin, vmax=vmax, marker=marker, s=46, edgecolors=color, linewidths=1.6,
                            label=mode)
            up = gm[gm["imag"] >= 0]
            ax.plot(up["real"], up["imag"], color=color, lw=0.7, alpha=0.6, zorder=0)
        ax.set_xscale("symlog", linthresh=1e-4)
        lo_real = float(g["real"].min())
        ax.set_xlim(1.8 * lo_real, 3e-4)
        _symlog_ticks(ax, 1.8 * lo_real)
        ax.set_ylim(-imag_lim, imag_lim)
        ax.axhline(0, color="k", lw=0.5)
        if not (g["imag"] != 0).any():
            ax.text(0.5, 0.06, "all poles real (imag = 0)", transform=ax.transAxes, ha="center", fontsize=8, color="0.3")
        ax.set_title(f"poles vs {name}")
        ax.set_xlabel("real part [1/s] (symlog)")
        ax.set_ylabel("imaginary part [rad/s]")
        ax.grid(True, alpha=0.3)
        if sc is not None:
            cbar = fig.colorbar(sc, ax=ax, shrink=0.8)
            zero = "; 0: lowest colour" if (values <= 0).any() else ""
            cbar.set_label(f"log10({name} / {unit}){zero}", fontsize=8)
        if col == 0:
            ax.legend(fontsize=7, loc="upper left")
        # middle: decay rate of every mode vs the parameter value
        ax = axes[1, col]
        for mode in modes:
            gm = g[(g["mode"] == mode) & (g["imag"] >= 0)]
            if mode == "energy (SOC)" or gm.empty:
                continue
            color, marker = style[mode]
            ax.plot(gm["value"], -gm["real"], marker=marker, color=color, label=mode)
        ax.axvline(nominal, color="k", ls=":", lw=0.8, label="paper value")
        _value_axis(ax, values)
        ax.set_yscale("log")
        ax.set_xlabel(f"{name} [{unit}]")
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
        _value_axis(ax3, values)
        ax3.set_ylim(0, 1.15 * max(float(zeta["drivetrain_damping_ratio"].max()), 1.0))
        ax3.set_xlabel(f"{name} [{unit}]")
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
    from studies import cli

    raise SystemExit(cli.main(STUDY))
