"""Energy and charge balance of every time-domain study (reliability check, issue 6).

For each simulated scenario (the step-load runs of :mod:`studies.step_load`, motoring and regen
of :mod:`studies.regen`, the start-up of :mod:`studies.startup`), every term of

    E_source = E_Rth + E_Rs + E_Ra + E_friction + E_load + E_coupling + dE_Cth + dE_La + dE_Jeq

(J, exact, see :mod:`model.energy`) and the residual; and the charge balance
``SOC(end) - SOC(0) = -int(ia dt)/Qnom``.  The scenarios are re-simulated here by calling the
studies' own functions (they are deterministic and take milliseconds).

``coupling`` is ``int (Kv - Kt) ia wm dt``: zero when ``Kt = Kv`` (SI units, lossless conversion).
With ``Kt != Kv`` it is the energy the model creates or destroys in the motor; the balance still
closes *because* it is booked, and a non-zero value is a warning about the parameters, not a
numerical error.  Output: ``tables/energy_balance.csv``.
"""

from __future__ import annotations

import pandas as pd

import model
from model import energy
from studies import registry, regen, startup, step_load
from studies.common import step_settings, step_simulation
from studies.output import write_csv
from studies.output.markdown import md_table


def report_section(t: dict, ctx: dict) -> list[str]:
    eb = t["energy_balance"]
    return ["## 7. Energy and charge balance", "",
            md_table(eb[["study", "case", "formulation", "source_J", "residual_J", "relative_residual",
                         "charge_relative_residual"]], 3), ""]


STUDY = registry.Study(
    name="energy_balance", order=70, category="7. Checks", reads=("step_load", "regen", "startup"),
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
                     "charge_C": q, "soc_change": dsoc, "soc_change_from_charge": expected,
                     "charge_relative_residual": (dsoc - expected) / abs(expected) if expected else 0.0})
    return pd.DataFrame(rows)


def main(config: dict, outputs: dict, config_text: str | None = None) -> None:
    write_csv(compute(model.Parameters.from_config(config), STUDY.settings(config)), outputs["table"])


if __name__ == "__main__":  # python -m studies.energy_balance --help
    raise SystemExit(registry.cli(STUDY))
