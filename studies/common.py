"""Plumbing shared by the studies: config, parameters, the load-step scenario, the logs call.

File output (atomic writes, CSV, PNG, MCAP/Rerun) and figure style live in :mod:`studies.output`.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

import model
from model.core.simulate import Simulation

MODEL_NAMES = {"paper": "unified", "thevenin": "unified_thevenin"}
FORMULATION_LABEL = {"paper": "unified (paper, Fig. 3)", "thevenin": "unified (series Thevenin)"}


def load_config(path: str | os.PathLike) -> dict[str, Any]:
    import yaml

    with open(path) as f:
        return yaml.safe_load(f)


def parameters(config: dict[str, Any]) -> model.Parameters:
    return model.Parameters.from_config(config)


# ---------------------------------------------------------------------------- documented blanks
def at_origin(df):
    """Rows of a modes table whose pole is at the origin: no time constant, no damping ratio
    (a ``blanks`` rule of the declarations, :class:`studies.registry.Output`)."""
    return df["natural_freq_rad_s"] == 0


#: The blanks of every modes table: time constant and damping ratio of a pole at the origin.
MODE_BLANKS = {"time_constant_s": at_origin, "damping_ratio": at_origin}


# ---------------------------------------------------------------------------- scenarios
def start_state(p: model.Parameters, formulation: str, start: str, Voc: float, T_load: float) -> np.ndarray:
    """Initial state: ``"paper"`` = the configured ``initial_state``; ``"equilibrium"`` = the
    equilibrium for constant inputs ``(Voc, T_load)`` with SOC at the configured initial SOC."""
    if start == "paper":
        return model.initial_state_vector(p, formulation)
    if start == "equilibrium":
        sys = model.unified(p, formulation)
        x, _ = model.equilibrium(sys, np.array([Voc, T_load]), {"SOC": p.initial_state.SOC})
        return x
    raise ValueError(f"start = {start!r}: must be 'equilibrium' or 'paper'")


def load_step(p: model.Parameters, formulation: str, *, T_before: float, T_after: float, t_step: float,
              horizon: float, dt: float, start: str = "equilibrium") -> Simulation:
    """The load-torque step of Section 6.2 at constant ``Voc`` (the configured battery ``Voc``)."""
    sys = model.unified(p, formulation, extended=True)
    Voc = p.battery.Voc
    t = model.time_grid(horizon, dt, [t_step])
    u = model.step_inputs(t, Voc, T_before, T_after, t_step)
    x0 = start_state(p, formulation, start, Voc, T_before)
    return model.simulate(sys, t, u, x0, meta={"formulation": formulation, "start": start, "t_step_s": t_step,
                                               "T_before_Nm": T_before, "T_after_Nm": T_after})


def step_settings(studies: Mapping[str, Any], study: str = "step_load") -> dict[str, Any]:
    """Settings of a load-step study: ``regen`` inherits everything but the torque from ``step_load``.

    ``studies`` is ``config["studies"]`` (or any mapping with its ``step_load`` and ``study``
    sections); the whole config is accepted too (its ``studies`` section is used).
    """
    if "studies" in studies:
        studies = studies["studies"]
    base = dict(studies["step_load"])
    if study != "step_load":
        base.update(studies.get(study, {}))
    return base


def step_simulation(p: model.Parameters, formulation: str, s: dict[str, Any], start: str | None = None,
                    long: bool = False) -> Simulation:
    """The configured step scenario; ``long=True`` uses the SOC horizon and step (Fig. 11)."""
    return load_step(p, formulation, T_before=s["T_load_before_Nm"], T_after=s["T_load_step_Nm"],
                     t_step=s["t_step_s"], horizon=s["soc_horizon_s"] if long else s["horizon_s"],
                     dt=s["soc_dt_s"] if long else s["dt_s"], start=start or s["start"])


# ---------------------------------------------------------------------------- logs
def write_study_logs(sim: Simulation, p: model.Parameters, formulation: str, study: str, mcap_path, rrd_path,
                     settings: dict, config_text: str | None = None) -> None:
    """The study's MCAP and Rerun logs, through the one writer :func:`studies.output.logs.write_logs`."""
    from studies.output.logs import write_logs

    poles = model.modes(model.unified(p, formulation))
    write_logs(sim, p, formulation, study, mcap_path, rrd_path, settings=settings, poles=poles,
               config_text=config_text)


def with_units(df: pd.DataFrame) -> pd.DataFrame:
    """``real_1_s`` and ``imag_rad_s`` beside ``real`` and ``imag``: the same values, with their unit in
    the name (``real``/``imag`` stay: column names are a contract, so the unit is added, not renamed)."""
    df = df.copy()
    at = df.columns.get_loc("imag") + 1
    df.insert(at, "imag_rad_s", df["imag"].to_numpy())
    df.insert(at, "real_1_s", df["real"].to_numpy())
    return df
