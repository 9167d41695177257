"""Study 2, drivetrain-only comparison (paper Section 6.4.1): which battery element moves which pole.

The battery is added in two steps, and each pole is followed through them:

1. ``drivetrain_only``     ideal source, armature loop resistance ``Ra`` (paper Section 4.3.1);
2. ``drivetrain_with_Rs``  the battery's series resistance ``Rs`` added to the loop (no dynamics);
3. ``unified``             the ``Rth || Cth`` pair and the SOC integrator added (paper Fig. 3).

``moved_by`` names the element added at that step and ``shift_from_previous_rad_s`` how far the
pole moved (|delta lambda|).  ``drivetrain_damping_ratio`` is the damping ratio of the drivetrain
pair's second-order factor (:func:`model.analysis.modes.drivetrain_damping_ratio`): < 1 for the complex
pair, > 1 once ``Rs`` splits it into two real poles (the per-pole ``damping_ratio`` is then 1).  Output: ``tables/drivetrain_comparison.csv``, ``figures/drivetrain_comparison.png``.
Model functions: :func:`model.drivetrain_only`, :func:`model.unified`, :func:`model.analysis.modes`.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

import model
from model.analysis.modes import drivetrain_damping_ratio
from studies import registry
from studies.common import MODE_BLANKS, with_units
from studies.output import new_figure, save_figure, write_csv
from studies.output.markdown import md_table


def report_section(t: dict, ctx: dict) -> list[str]:
    dc = t["drivetrain_comparison"]
    return ["## Drivetrain-only comparison (Section 6.4.1)", "",
            "The battery is added in two steps: first its series resistance `Rs` alone, then the `Rth` parallel `Cth` "
            "pair and the SOC integrator. `shift_from_previous_rad_s` is how far each pole moved at that step.", "",
            md_table(dc[["mode", "model", "real", "imag", "damping_ratio", "shift_from_previous_rad_s", "moved_by"]]), "",
            "![drivetrain comparison](figures/drivetrain_comparison.png)", ""]


STUDY = registry.Study(
    name="drivetrain_comparison", order=20, category="Drivetrain-only comparison", reads=(),
    outputs={
        "table": registry.table("tables/drivetrain_comparison.csv", "drivetrain_comparison", golden=True,
                                columns=["mode", "model", "real", "imag", "real_1_s", "imag_rad_s", "moved_by"],
                                blanks={**MODE_BLANKS, "shift_from_previous_rad_s":
                                        lambda df: df["moved_by"].str.startswith("introduced")}),
        "fig": registry.figure("figures/drivetrain_comparison.png", "drivetrain_comparison"),
    },
    report=report_section,
)

STAGES = [
    ("drivetrain_only", "Ra (ideal source)", None),
    ("drivetrain_with_Rs", "Ra + Rs", "Rs"),
    ("unified", "Ra + Rs + Rth||Cth + SOC", "Rth||Cth"),
]
COLUMNS = ["mode", "model", "battery_elements", "real", "imag", "real_1_s", "imag_rad_s", "natural_freq_rad_s", "damping_ratio",
           "time_constant_s", "shift_from_previous_rad_s", "moved_by", "drivetrain_damping_ratio"]


def _match(prev: np.ndarray, new: np.ndarray) -> list[int | None]:
    """For each new pole, the index of the previous-stage pole it continues (greedy, nearest by
    order of real part; extra new poles are 'introduced')."""
    order_prev = sorted(range(prev.size), key=lambda i: (prev[i].real, -prev[i].imag))
    order_new = sorted(range(new.size), key=lambda i: (new[i].real, -new[i].imag))
    out: list[int | None] = [None] * new.size
    for i_new, i_prev in zip(order_new, order_prev):
        out[i_new] = i_prev
    return out


def compute(p: model.Parameters, settings: dict) -> pd.DataFrame:
    """The poles of each stage and how far each moved (``settings``: none are read)."""
    systems = {"drivetrain_only": model.drivetrain_only(p), "drivetrain_with_Rs": model.drivetrain_only(p, True),
               "unified": model.unified(p, "paper")}
    rows, prev = [], None
    for name, elements, added in STAGES:
        m = model.modes(systems[name], name)
        zeta_pair = drivetrain_damping_ratio(systems[name])
        lam = (m["real"] + 1j * m["imag"]).to_numpy()
        if prev is None:
            match, prev_lam = [None] * lam.size, None
        else:
            # only the drivetrain poles continue: match among the poles that are not new battery modes
            prev_lam = prev
            fast = np.argsort(lam.real)[: prev.size]
            sub = _match(prev, lam[fast])
            match = [None] * lam.size
            for k, j in zip(fast, sub):
                match[k] = j
        for k, r in m.iterrows():
            j = match[k]
            if prev_lam is None:
                shift, moved = 0.0, "-"
            elif j is None:
                shift, moved = np.nan, f"introduced by {'the SOC integrator (Qnom)' if r['mode'] == 'energy (SOC)' else added}"
            else:
                shift = float(abs(lam[k] - prev_lam[j]))
                moved = added
            rows.append({"mode": r["mode"], "model": name, "battery_elements": elements, "real": r["real"],
                         "imag": r["imag"], "natural_freq_rad_s": r["natural_freq_rad_s"],
                         "damping_ratio": r["damping_ratio"], "time_constant_s": r["time_constant_s"],
                         "shift_from_previous_rad_s": shift, "moved_by": moved,
                         "drivetrain_damping_ratio": zeta_pair})
        prev = lam
    return with_units(pd.DataFrame(rows, columns=[c for c in COLUMNS if c not in ("real_1_s", "imag_rad_s")]))


def figure(df: pd.DataFrame):
    # a fixed layout (that of the constrained layout at the paper's values): one draw in savefig, not two
    fig, axes = new_figure(1, 2, size=(12, 5), layout=None)
    fig.subplots_adjust(left=0.046, right=0.995, bottom=0.16, top=0.95, wspace=0.115)
    style = {"drivetrain_only": ("C1", "s", 70), "drivetrain_with_Rs": ("C2", "^", 160), "unified": ("C0", "o", 22)}
    for ax, linthresh in zip(axes[0], (1e-3, None)):
        for name, g in df.groupby("model", sort=False):
            color, marker, size = style[name]
            filled = name == "unified"        # small filled dots inside the large hollow triangles
            ax.scatter(g["real"], g["imag"], s=size, marker=marker, facecolors=color if filled else "none",
                       edgecolors=color, linewidths=1.5,
                       label=f"{name}: {g['battery_elements'].iloc[0]} (zeta_pair = {g['drivetrain_damping_ratio'].iloc[0]:.3g})")
        ax.axhline(0, color="k", lw=0.5)
        ax.axvline(0, color="k", lw=0.5)
        ax.grid(True, alpha=0.3)
        ax.set_xlabel("real part [1/s]" + (" (symlog)" if linthresh else ""))
        ax.set_ylabel("imaginary part [rad/s]")
        if linthresh:
            ax.set_xscale("symlog", linthresh=linthresh)
    lo = float(df["real"].min())
    axes[0, 0].set_title("All poles")
    axes[0, 0].set_xlim(2.0 * lo, 1e-3)
    axes[0, 1].set_xlim(1.15 * lo, -0.05 * lo)
    axes[0, 1].set_title("Drivetrain poles: Rs splits the complex pair")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=8, loc="lower center", ncols=3)
    return fig


def main(config: dict, outputs: dict, config_text: str | None = None) -> None:
    df = compute(model.Parameters.from_config(config), STUDY.settings(config))
    write_csv(df, outputs["table"])
    save_figure(figure(df), outputs["fig"])


if __name__ == "__main__":  # python -m studies.drivetrain_comparison --help
    from studies import cli

    raise SystemExit(cli.main(STUDY))
