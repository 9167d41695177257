"""Energy and charge balance of every time-domain study (reliability check, issue 6).

For each simulated scenario (the step-load runs of :mod:`studies.step_load`, motoring and regen
of :mod:`studies.regen`, the start-up of :mod:`studies.startup`), every term of

    E_source = E_Rth + E_Rs + E_Ra + E_friction + E_load + E_coupling + dE_Cth + dE_La + dE_Jeq

(J, exact, see :mod:`model.analysis.energy`) and the residual; and the charge balance
``SOC(end) - SOC(0) = -int(ia dt)/Qnom``.  The scenarios are re-simulated here by calling the
studies' own functions (they are deterministic and take milliseconds).

``coupling`` is ``int (Kv - Kt) ia wm dt``: zero when ``Kt = Kv`` (SI units, lossless conversion).
With ``Kt != Kv`` it is the energy the model creates or destroys in the motor; the balance still
closes *because* it is booked, and a non-zero value is a warning about the parameters, not a
numerical error.

``source_charge_C`` is the charge out of the ideal source (``source_J / Voc``, ``Voc`` constant
in every scenario) beside ``charge_C``, the charge through the terminals that SOC integrates.  In
the series Thevenin circuit they are equal; in the paper's formulation SOC integrates the terminal
current, most of which, over a short run, comes out of the node-to-ground ``Cth`` and not out of
the source, so SOC there is not the charge drawn from the source.  ``capacitor_share`` is the
share of the supply released by ``Cth``: ``-delta_Cth_J / (source_J - delta_Cth_J)`` (it depends
on the run's length: compare the 6 s and the 3600 s ``soc_horizon`` rows).
Output: ``tables/energy_balance.csv``.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

import model
from model.analysis import energy
from studies import registry, regen, startup, step_load
from studies.common import step_settings, step_simulation
from studies.output import write_csv
from studies.output.markdown import md_table


def report_section(t: dict, ctx: dict) -> list[str]:
    eb = t["energy_balance"]
    return ["## Energy and charge balance", "",
            md_table(eb[["study", "case", "formulation", "source_J", "residual_J", "relative_residual",
                         "charge_relative_residual"]], 3), "",
            "Who supplies the energy (`capacitor_share`: released by `Cth` over the supply) and the charge out of "
            "the ideal source beside the charge through the terminals that SOC integrates:", "",
            md_table(eb[["study", "case", "formulation", "horizon_s", "capacitor_share", "charge_C",
                         "source_charge_C"]], 3), "",
            "In the paper's formulation SOC counts the terminal charge, not the source's: over a short run most of "
            "it comes out of `Cth`, so SOC there is not the charge the source delivered.", ""]


STUDY = registry.Study(
    name="energy_balance", order=70, category="Energy and charge balance", reads=("step_load", "regen", "startup"),
    uses=("step_load", "regen", "startup"),
    outputs={
        "table": registry.table("tables/energy_balance.csv", "energy_balance",
                                columns=["study", "source_J", "Rth_J", "Rs_J", "Ra_J", "friction_J", "load_J",
                                         "delta_Cth_J", "delta_La_J", "delta_Jeq_J", "residual_J",
                                         "relative_residual"]),
    },
    report=report_section,
)


def scenarios(p: model.Parameters, settings: dict) -> dict:
    """``{(study, case, formulation): Simulation}`` for every time-domain study (``settings``: the
    ``step_load``, ``regen`` and ``startup`` sections, or the whole ``config["studies"]``)."""
    out = {}
    _, sims = step_load.compute(p, step_settings(settings, "step_load"))
    s = step_settings(settings, "step_load")
    for (f, start), sim in sims.items():
        out[("step_load", f"start={start}", f)] = sim
    for f in model.FORMULATIONS:                       # the Fig. 11 SOC horizon
        out[("step_load", f"soc_horizon,start={s['start']}", f)] = step_simulation(p, f, s, long=True)
    for (case, f), sim in regen.simulations(p, settings).items():
        out[("regen", case, f)] = sim
    _, sims = startup.compute(p, settings["startup"])
    for f, sim in sims.items():
        out[("startup", "start=paper", f)] = sim
    return out


def source_charge(sim, source_J: float) -> float:
    """Charge out of the ideal source ``Voc`` [C]: ``E_source / Voc`` (``Voc`` is constant in every
    scenario here; a varying ``Voc`` would need the source current itself, so it is refused)."""
    voc = sim["Voc"]
    if not np.all(voc == voc[0]) or voc[0] == 0:
        raise ValueError(f"source charge: Voc must be constant and non-zero over the run (got {voc.min()}..{voc.max()})")
    return float(source_J / voc[0])


def capacitor_share(b: dict) -> float:
    """Share of the supply (source out + energy released by Cth) that Cth released:
    ``-dE_Cth / (E_source - dE_Cth)``; ~1 when Cth does the work, ~0 when the source does."""
    supply = b["source"] - b["delta_Cth"]
    return float(-b["delta_Cth"] / supply) if supply else float("nan")


def compute(p: model.Parameters, settings: dict) -> pd.DataFrame:
    rows = []
    for (study, case, f), sim in scenarios(p, settings).items():
        b = energy.energy_balance(sim, p, f)
        q = energy.charge_drawn(sim, p, f)[-1]
        dsoc = float(sim["SOC"][-1] - sim["SOC"][0])
        expected = -q / p.battery.Qnom
        rows.append({"study": study, "case": case, "formulation": f, "horizon_s": float(sim.t[-1]),
                     "steps": int(sim.t.size - 1),
                     **{f"{k}_J": v for k, v in b.items() if k not in ("relative_residual",)},
                     "relative_residual": b["relative_residual"],
                     "charge_C": q, "source_charge_C": source_charge(sim, b["source"]),
                     "capacitor_share": capacitor_share(b),
                     "soc_change": dsoc, "soc_change_from_charge": expected,
                     "charge_relative_residual": (dsoc - expected) / abs(expected) if expected else 0.0})
    return pd.DataFrame(rows)


def main(config: dict, outputs: dict, config_text: str | None = None) -> None:
    write_csv(compute(model.Parameters.from_config(config), STUDY.settings(config)), outputs["table"])


if __name__ == "__main__":  # python -m studies.energy_balance --help
    from studies import cli

    raise SystemExit(cli.main(STUDY))
