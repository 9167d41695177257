"""Study 1, baseline poles (paper Fig. 12): ``tables/poles.csv`` and ``figures/poles.png``.

Model functions behind it: :func:`model.unified`, :func:`model.drivetrain_only`,
:func:`model.battery_only`, :func:`model.analysis.modes`.
"""

from __future__ import annotations

import pandas as pd

import model
from studies import registry
from studies.common import MODE_BLANKS, with_units
from studies.output import new_figure, save_figure, write_csv
from studies.output.markdown import md_table, poles as _poles


def state_absent(df: pd.DataFrame) -> pd.Series:
    """A blank participation means the model has no such state: the others then sum to 1."""
    cols = [c for c in df.columns if c.startswith("participation_")]
    return (df[cols].sum(axis=1, skipna=True) - 1).abs() < 1e-9


def report_section(t: dict, ctx: dict) -> list[str]:
    poles, paper = t["poles"], ctx["paper"]
    st = paper["statements"]
    u = poles[poles["model"] == "unified"]
    d = poles[poles["model"] == "drivetrain_only"]
    return ["## Baseline poles (paper Fig. 12)", "",
            "| quantity | paper | reproduced |", "|---|---|---|",
            f"| unified poles | {', '.join(f'{v:g}' for v in paper['poles']['unified']['values'])} | "
            f"{_poles(u)} |",
            f"| drivetrain-only poles | {_poles(pd.DataFrame(paper['poles']['drivetrain_only']))} | {_poles(d)} |",
            f"| stability | {st['stability']} | non-integrator poles max real part "
            f"{u[u['natural_freq_rad_s'] > 0]['real'].max():.4g} 1/s; poles at the origin: "
            f"{int((u['natural_freq_rad_s'] == 0).sum())} ({', '.join(u[u['natural_freq_rad_s'] == 0]['mode'])}) |",
            "", md_table(u[["real", "imag", "natural_freq_rad_s", "damping_ratio", "time_constant_s", "mode"]]), "",
            "Mode labels come from participation factors (`model/analysis/modes.py`), not from position.", "",
            "![poles](figures/poles.png)", ""]


STUDY = registry.Study(
    name="poles", order=10, category="Baseline poles", reads=("poles",),
    outputs={
        "table": registry.table("tables/poles.csv", "poles_table", golden=True,
                                columns=["model", "real", "imag", "real_1_s", "imag_rad_s", "natural_freq_rad_s", "damping_ratio",
                                         "time_constant_s", "mode"],
                                blanks={**MODE_BLANKS, **{f"participation_{x}": state_absent for x in model.STATES}}),
        "fig": registry.figure("figures/poles.png", "poles"),
    },
    report=report_section,
)

MARKERS = {"unified": ("o", "C0"), "unified_thevenin": ("+", "C3"), "drivetrain_only": ("s", "C1"),
           "drivetrain_with_Rs": ("^", "C2"), "battery_only": ("x", "C4")}


def systems(p: model.Parameters) -> dict[str, object]:
    """Every model whose poles the project reports, by the name used in all tables."""
    return {
        "unified": model.unified(p, "paper"),
        "unified_thevenin": model.unified(p, "thevenin"),
        "drivetrain_only": model.drivetrain_only(p),
        "drivetrain_with_Rs": model.drivetrain_only(p, include_Rs=True),
        "battery_only": model.battery_only(p),
    }


def compute(p: model.Parameters, settings: dict) -> pd.DataFrame:
    """The modes of every model of :func:`systems` (``settings``: ``studies.poles``, empty)."""
    frames = [model.modes(sys, name) for name, sys in systems(p).items()]
    cols = ["model", "real", "imag", "natural_freq_rad_s", "damping_ratio", "time_constant_s", "mode", "dominant_state"]
    df = pd.concat(frames, ignore_index=True)
    return with_units(df[cols + [f"participation_{s}" for s in model.STATES]])


def figure(df: pd.DataFrame):
    fig, axes = new_figure(1, 1, size=(8, 4.5))
    ax = axes[0, 0]
    for name, g in df.groupby("model", sort=False):
        marker, color = MARKERS.get(name, ("o", "k"))
        ax.scatter(g["real"], g["imag"], marker=marker, color=color, s=60, label=name,
                   facecolors="none" if marker in "os^" else None)
    for _, r in df[df["model"] == "unified"].iterrows():
        ax.annotate(f"{r['real']:.4g}\n{r['mode']}", (r["real"], r["imag"]), textcoords="offset points",
                    xytext=(0, 12), ha="center", fontsize=7)
    ax.set_xscale("symlog", linthresh=1e-3)
    ax.axvline(0, color="k", lw=0.5)
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("real part [1/s] (symlog)")
    ax.set_ylabel("imaginary part [rad/s]")
    ax.set_title("Poles of the unified, drivetrain-only and battery-only models")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return fig


def main(config: dict, outputs: dict, config_text: str | None = None) -> None:
    p = model.Parameters.from_config(config)
    df = compute(p, STUDY.settings(config))
    write_csv(df, outputs["table"])
    save_figure(figure(df), outputs["fig"])


if __name__ == "__main__":  # python -m studies.poles --help
    from studies import cli

    raise SystemExit(cli.main(STUDY))
