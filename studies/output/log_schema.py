"""The logs' schema: what an MCAP (``.mcap``) and a Rerun (``.rrd``) log of a simulation holds.

A leaf module of the log writer: it imports :mod:`model` and nothing of ``studies``.  The writer's
entry point (:mod:`studies.output.logs`, :func:`~studies.output.logs.write_logs`) and its two
halves (:mod:`studies.output.mcap_log`, :mod:`studies.output.rerun_log`) import it, and it imports
none of them, so the three share one definition of the format without an import cycle:

- the names of the format: application id, timeline, metadata and attachment names, MCAP chunk
  size and profile, the JSON Schema dialect, each topic's description and Rerun row;
- the fields: :class:`Field`, the catalogue of known signals :data:`CATALOGUE` (:class:`Known`:
  topic, field, Rerun entity, unit, description, colour and where the value comes from),
  :func:`fields_for` (the fields a simulation logs) and :func:`log_fields`;
- the values: :func:`log_signals` (every logged signal as written to both files) and
  :func:`time_ns` (the time stamps);
- the JSON text of the logs (:func:`to_json`: deterministic, ``repr`` floats) and
  :func:`formulation_text`;
- :class:`LogRecord`: everything both writers need, validated once by
  :func:`studies.output.logs.write_logs` before any file is opened.

The fields table, the file layout and the determinism rules are documented in
:mod:`studies.output.logs`, the writer's reference.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

import model
from model.analysis import energy as _energy
from model.core.parameters import Parameters
from model.core.simulate import Simulation
from model.core.statespace import FORMULATIONS, SIGNAL_UNITS

__all__ = ["Field", "Known", "CATALOGUE", "FIELDS", "TOPICS", "OTHER_TOPIC", "LOSS_TERMS", "fields_for",
           "log_fields", "log_signals", "time_ns", "to_json", "formulation_text", "LogRecord", "APP_ID", "TIMELINE",
           "METADATA_NAME", "POLES_METADATA_NAME", "CONFIG_ATTACHMENT", "CONFIG_MEDIA_TYPE", "CHUNK_SIZE",
           "MCAP_PROFILE", "JSON_SCHEMA_DIALECT", "TOPIC_DOC", "TOPIC_ROW"]

APP_ID = "ev_powertrain"
#: Rerun timeline of the simulated time (a duration, integer nanoseconds).
TIMELINE = "sim_time"
METADATA_NAME = "ev_powertrain"
POLES_METADATA_NAME = "poles"
CONFIG_ATTACHMENT = "config.yaml"
CONFIG_MEDIA_TYPE = "application/yaml"
#: Uncompressed MCAP chunk size [bytes]: small enough that a time seek decodes little.
CHUNK_SIZE = 256 * 1024
#: No well-known MCAP profile applies (plain JSON messages).
MCAP_PROFILE = ""
JSON_SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"
#: Topic of the signals a simulation has and the catalogue does not know.
OTHER_TOPIC = "/signals"
#: Components of the ``E_losses`` field, summed left to right.
LOSS_TERMS = ("Rth", "Rs", "Ra", "friction")

#: Description of each topic (the MCAP JSON Schema's ``description``).
TOPIC_DOC = {
    "/inputs": "Model inputs u = [Voc, T_load], held constant on [t[k], t[k+1]) (zero-order hold).",
    "/battery": "Thevenin battery: capacitor state, terminal voltage, state of charge, current, power.",
    "/motor": "DC-equivalent PMSM drivetrain referred to the motor shaft.",
    "/energy": ("Cumulative energies from t[0], exact for piecewise-constant inputs "
                "(model.analysis.energy.energies, Van Loan)."),
    OTHER_TOPIC: "Signals of the simulated system without a catalogue entry (units from model.core.statespace).",
}
#: Name of each topic's row in the Rerun blueprint.
TOPIC_ROW = {"/inputs": "inputs", "/battery": "battery", "/motor": "motor", OTHER_TOPIC: "signals"}


@dataclass(frozen=True)
class Field:
    """One logged signal: MCAP ``topic``/``name``, Rerun ``entity``, ``unit``, meaning, colour."""

    topic: str
    name: str
    entity: str
    unit: str
    description: str
    color: tuple[int, int, int]

    @property
    def label(self) -> str:
        """Series name shown by Rerun, e.g. ``"Vc [V]"``."""
        return f"{self.name} [{self.unit}]"


@dataclass(frozen=True)
class _Values:
    """What a catalogue entry's value is computed from (``sim``, ``P`` powers, ``E`` energies)."""

    sim: Simulation
    P: pd.DataFrame | None
    E: pd.DataFrame | None


@dataclass(frozen=True)
class Known:
    """A catalogue entry: a signal the writer knows, when it applies and how to get its value.

    ``needs``: the simulation's signals it requires (all of them); ``energy``: it comes from
    :mod:`model.analysis.energy` and so needs a unified-model formulation; ``description``: text, or
    ``{formulation: text}`` with key ``None`` for a system without a formulation.
    """

    topic: str
    name: str
    entity: str
    unit: str
    description: str | Mapping[str | None, str]
    color: tuple[int, int, int]
    needs: tuple[str, ...]
    value: Callable[[_Values], np.ndarray]
    energy: bool = False

    def field(self, formulation: str | None) -> Field:
        d = self.description if isinstance(self.description, str) else self.description[formulation]
        return Field(self.topic, self.name, self.entity, self.unit, d, self.color)


def _signal(name: str):
    return lambda v: v.sim[name]


def _losses(v: _Values) -> np.ndarray:
    losses = v.E[f"E_{LOSS_TERMS[0]}_J"].to_numpy()
    for name in LOSS_TERMS[1:]:
        losses = losses + v.E[f"E_{name}_J"].to_numpy()
    return losses


def _battery_current(v: _Values) -> np.ndarray:
    names = v.sim.inputs + v.sim.outputs + v.sim.states
    return v.sim["iL"] if "iL" in names else v.sim["ia"]


_VC_DOC = {
    "paper": ("Thevenin capacitor voltage, node to ground, fed from Voc through Rth "
              "(paper formulation: Vterm = Vc - Rs ia; ~Voc at rest)"),
    "thevenin": ("voltage across the Rth || Cth pair (Thevenin formulation, polarisation, positive while "
                 "discharging: Vterm = Voc - Vc - Rs ia; 0 at rest)"),
    None: "Thevenin capacitor state (its meaning depends on the formulation)",
}
_SOURCE_DOC = {
    "paper": "energy out of the ideal Voc source, integral of Voc (Voc - Vc)/Rth dt",
    "thevenin": "energy out of the ideal Voc source, integral of Voc ia dt",
}

#: Every signal the writer knows, in file order.  A simulation logs the entries whose ``needs``
#: it has (energy entries only with a unified-model formulation); the unified model has them all.
CATALOGUE: tuple[Known, ...] = (
    Known("/inputs", "Voc", "inputs/Voc", "V", "open-circuit voltage (input)", (31, 119, 180),
          ("Voc",), _signal("Voc")),
    Known("/inputs", "T_load", "inputs/T_load", "N m", "load torque at the motor shaft (input)", (255, 127, 14),
          ("T_load",), _signal("T_load")),
    Known("/battery", "Vc", "battery/Vc", "V", _VC_DOC, (44, 160, 44), ("Vc",), _signal("Vc")),
    Known("/battery", "Vterm", "battery/Vterm", "V", "battery terminal voltage (= motor voltage Va)",
          (214, 39, 40), ("Vterm",), _signal("Vterm")),
    Known("/battery", "SOC", "battery/SOC", "1", "state of charge", (148, 103, 189), ("SOC",), _signal("SOC")),
    Known("/battery", "iL", "battery/current", "A", "battery current iL = ia (positive discharging)",
          (140, 86, 75), ("ia", "Vterm"), _battery_current),
    Known("/battery", "P_battery", "battery/power", "W",
          "electrical power at the battery terminals, Vterm ia (positive discharging)", (227, 119, 194),
          ("Vterm", "ia"), lambda v: v.P["P_battery_W"].to_numpy(), energy=True),
    Known("/motor", "ia", "motor/ia", "A", "armature current", (140, 86, 75), ("ia",), _signal("ia")),
    Known("/motor", "wm", "motor/wm", "rad/s", "motor angular speed", (23, 190, 207), ("wm",), _signal("wm")),
    Known("/motor", "Te", "motor/Te", "N m", "electromagnetic torque Te = Kt ia", (188, 189, 34),
          ("Te",), _signal("Te")),
    Known("/energy", "E_battery", "energy/battery", "J",
          "cumulative electrical energy out of the battery terminals, integral of Vterm ia dt", (214, 39, 40),
          ("Vterm", "ia"), lambda v: v.E["E_battery_J"].to_numpy(), energy=True),
    Known("/energy", "E_losses", "energy/losses", "J",
          "cumulative losses: Joule in Rth, Rs, Ra plus viscous friction Beq wm^2", (127, 127, 127),
          ("ia", "wm"), _losses, energy=True),
    Known("/energy", "E_mechanical", "energy/mechanical", "J",
          "cumulative electromagnetic energy to the shaft, integral of Kt ia wm dt", (23, 190, 207),
          ("ia", "wm"), lambda v: v.E["E_mechanical_J"].to_numpy(), energy=True),
    Known("/energy", "E_load", "energy/load", "J",
          "cumulative work against the load torque, integral of T_load wm dt (negative in regeneration)",
          (255, 127, 14), ("T_load", "wm"), lambda v: v.E["E_load_J"].to_numpy(), energy=True),
    Known("/energy", "E_source", "energy/source", "J", _SOURCE_DOC, (31, 119, 180), ("Voc",),
          lambda v: v.E["E_source_J"].to_numpy(), energy=True),
)
#: The catalogue's topics, in file order.
TOPICS = tuple(dict.fromkeys(k.topic for k in CATALOGUE))
#: Signal names a catalogue entry logs under its own name (the rest go to :data:`OTHER_TOPIC`).
_CATALOGUED = {k.name for k in CATALOGUE} | {"iL"}
_OTHER_COLOR = (127, 127, 127)


def _check_formulation(formulation: str | None) -> None:
    if formulation is not None and formulation not in FORMULATIONS:
        raise ValueError(f"formulation = {formulation!r}: must be one of {list(FORMULATIONS)} "
                         "(a unified-model simulation) or None (any other system)")


def _names(sim: Simulation) -> tuple[str, ...]:
    return tuple(dict.fromkeys(sim.inputs + sim.outputs + sim.states))


def _applicable(sim: Simulation, formulation: str | None) -> list[Known]:
    have = set(_names(sim))
    return [k for k in CATALOGUE if set(k.needs) <= have and (formulation is not None or not k.energy)]


def fields_for(sim: Simulation, formulation: str | None = None) -> tuple[Field, ...]:
    """The fields ``sim`` logs, in file order: the catalogue entries it has the signals for
    (energies only with a formulation), then its uncatalogued signals on :data:`OTHER_TOPIC`."""
    _check_formulation(formulation)
    known = [k.field(formulation) for k in _applicable(sim, formulation)]
    other = [Field(OTHER_TOPIC, name, f"signals/{name}", SIGNAL_UNITS.get(name, ""), f"signal {name} of the model",
                   _OTHER_COLOR) for name in _names(sim) if name not in _CATALOGUED]
    return tuple(known + other)


def log_fields(formulation: str = "paper") -> tuple[Field, ...]:
    """Every field of a unified-model log, in file order, with descriptions for ``formulation``."""
    if formulation not in FORMULATIONS:
        raise ValueError(f"formulation = {formulation!r}: must be one of {list(FORMULATIONS)}")
    return tuple(k.field(formulation) for k in CATALOGUE)


#: The unified model's fields with the paper formulation's descriptions (names, units, entities do
#: not depend on it).
FIELDS = log_fields("paper")

# ------------------------------------------------------------------------------------------ data
def time_ns(t: np.ndarray) -> np.ndarray:
    """Sample times as integer nanoseconds, ``round(t * 1e9)`` (the MCAP and Rerun time stamps)."""
    return np.array([round(float(x) * 1e9) for x in np.asarray(t, float)], dtype=np.int64)


def log_signals(sim: Simulation, p: Parameters, formulation: str | None) -> dict[tuple[str, str], np.ndarray]:
    """``{(topic, field): float64 array}`` of every logged signal, exactly as written to both files.

    With a ``formulation`` the simulation must be of ``model.unified(p, formulation, extended=True)``
    (every catalogue entry applies); with ``None`` it logs what it has (:func:`fields_for`).
    """
    _check_formulation(formulation)
    known = _applicable(sim, formulation)
    if formulation is not None:
        missing = sorted({n for k in CATALOGUE for n in k.needs} - set(_names(sim)))
        if missing or tuple(sim.inputs) != model.INPUTS:
            raise ValueError(f"sim: needs a simulation of model.unified(p, formulation, extended=True) "
                             f"(missing signals {missing}, inputs {sim.inputs}); pass formulation=None to log "
                             "another system")
    need_energy = any(k.energy for k in known)
    v = _Values(sim, _energy.powers(sim, p, formulation) if need_energy else None,
                _energy.energies(sim, p, formulation) if need_energy else None)
    raw = [(k.field(formulation), k.value(v)) for k in known]
    raw += [(f, sim[f.name]) for f in fields_for(sim, formulation) if f.topic == OTHER_TOPIC]
    out = {}
    for f, value in raw:
        arr = np.ascontiguousarray(value, dtype=np.float64)
        if arr.shape != sim.t.shape:
            raise ValueError(f"{f.topic}/{f.name}: shape {arr.shape}, expected {sim.t.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{f.topic}/{f.name}: not finite (JSON and the logs need finite values)")
        out[(f.topic, f.name)] = arr
    return out



def _plain(obj: Any) -> Any:
    """JSON fallback for numpy scalars/arrays, tuples and paths in settings."""
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    if isinstance(obj, (set, frozenset)):
        return sorted(obj)
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable: {obj!r}")


def to_json(obj: Any, **kw) -> str:
    """Deterministic JSON: insertion order kept, floats by ``repr`` (exact round trip), no NaN."""
    return json.dumps(obj, default=_plain, allow_nan=False, ensure_ascii=False, **kw)


def formulation_text(formulation: str | None) -> str:
    """The formulation as written in the logs (``"none"`` for a system without one)."""
    return "none" if formulation is None else formulation


@dataclass(frozen=True)
class LogRecord:
    """Everything both writers need, validated once before any file is opened (built by
    :func:`studies.output.logs.write_logs`; :func:`studies.output.mcap_log.write_mcap` and
    :func:`studies.output.rerun_log.write_rrd` read it)."""

    study: str
    formulation: str | None
    t: np.ndarray
    ns: np.ndarray
    fields: tuple[Field, ...]
    values: dict[tuple[str, str], np.ndarray]
    parameters: dict
    settings: dict
    metadata: dict[str, str]
    poles: list[dict[str, Any]] | None
    config_text: str | None
    recording_id: str
