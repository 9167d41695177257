"""The one writer of the time-domain studies' logs: MCAP (``.mcap``) and Rerun (``.rrd``).

Every time-domain study calls one function, and no study writes MCAP or Rerun code of its own::

    write_logs(sim, p, formulation, study, mcap_path, rrd_path, settings,
               poles=None, config_text=None, extra_metadata=None) -> None

``sim``          a :class:`model.Simulation` with named signals (``sim.inputs``, ``sim.outputs``,
                 ``sim.states``);
``p``            the :class:`model.Parameters` it was simulated with;
``formulation``  ``"paper"`` or ``"thevenin"``: ``sim`` is then a simulation of
                 ``model.unified(p, formulation, extended=True)`` and must carry every signal of
                 :data:`CATALOGUE` (outputs ``Vc, ia, wm, SOC, Vterm, Te``, inputs ``Voc, T_load``), the
                 energy fields included; ``None``: any other system, which logs whichever catalogued
                 signals it has (no energy fields) plus its uncatalogued signals on ``/signals``;
``study``        the study's name (``"step_load"``), used in ids and titles;
``mcap_path``,   where the two logs go, by convention ``{results}/logs/<study>.mcap`` and ``.rrd``
``rrd_path``     (parent directories are created);
``settings``     the study's settings (JSON-serialisable: str, numbers, bools, lists, dicts);
``poles``        optional :func:`model.modes` table (columns ``real``, ``imag``, ``mode``) for the
                 pole map;
``config_text``  optional text of the config file, stored verbatim;
``extra_metadata`` optional ``{key: value}`` added to the MCAP metadata record (strings as they are,
                 other values as JSON) and to the Rerun parameters document.

Fields: :func:`fields_for` derives them from the simulation's named signals through the catalogue
of known signals, :data:`CATALOGUE` (topic, field, Rerun entity, unit, description, colour, where
the value comes from), skipping the entries whose signals the simulation lacks.  For the unified
model that is every entry, in this order (units in every schema and series name):

======== ============ ================== ====== =============================================
topic    field        Rerun entity       unit   value
======== ============ ================== ====== =============================================
/inputs  Voc          inputs/Voc         V      input ``Voc``
/inputs  T_load       inputs/T_load      N m    input ``T_load``
/battery Vc           battery/Vc         V      state ``Vc`` (its meaning depends on the formulation)
/battery Vterm        battery/Vterm      V      output ``Vterm``
/battery SOC          battery/SOC        1      state ``SOC``
/battery iL           battery/current    A      battery current, signal ``iL`` or else ``= ia``
/battery P_battery    battery/power      W      ``energy.powers(...)["P_battery_W"]`` (``Vterm ia``)
/motor   ia           motor/ia           A      state ``ia``
/motor   wm           motor/wm           rad/s  state ``wm``
/motor   Te           motor/Te           N m    output ``Te = Kt ia``
/energy  E_battery    energy/battery     J      ``energy.energies(...)["E_battery_J"]``
/energy  E_losses     energy/losses      J      ``E_Rth + E_Rs + E_Ra + E_friction`` (in that order)
/energy  E_mechanical energy/mechanical  J      ``E_mechanical_J`` (``Kt ia wm``)
/energy  E_load       energy/load        J      ``E_load_J`` (``T_load wm``)
/energy  E_source     energy/source      J      ``E_source_J``
======== ============ ================== ====== =============================================

Every MCAP message also carries ``t`` [s], the sample time, exactly ``sim.t[k]``.

MCAP (``mcap`` 1.6): one JSON Schema (draft 2020-12, ``encoding="jsonschema"``) per topic, each
property with ``description`` and a custom ``unit`` key; ``message_encoding="json"``.  Message
``log_time = publish_time = round(t * 1e9)`` (simulated time, integer ns), ``sequence`` = sample
index; messages in time order, chunked (:data:`CHUNK_SIZE`, zstd) with every index and a
summary, so a reader can seek by time (``make_reader(f).iter_messages(starting_at=...,
ending_before=...)``; ``start_time``/``end_time`` are deprecated in 1.6).  A metadata record
:data:`METADATA_NAME` holds the parameters (``p.to_mapping()``), settings, formulation, study,
project version and numpy/scipy/control versions (JSON strings); a ``poles`` record holds the pole
table; the config text is the attachment :data:`CONFIG_ATTACHMENT` (``log_time = create_time = 0``).
No wall-clock time, fixed profile (``""``) and library strings and JSON with ``repr`` floats
(round-trips exactly): the same inputs give byte-identical ``.mcap`` files (with the same library
versions; the versions are recorded in the file).

Rerun (``rerun-sdk`` 0.41): one recording, application id :data:`APP_ID`, recording id
:func:`recording_id` (a uuid5 of study, formulation, parameters and settings: stable across runs,
distinct for different inputs, so two configurations opened together are not merged).  Each
signal is an entity logged with ``rr.send_columns`` against the duration timeline
:data:`TIMELINE` (integer ns, the same values as the MCAP log times), styled by a static
``rr.SeriesLines`` named ``"<symbol> [<unit>]"``.  No ``log_time``/``log_tick`` timeline and no
recording start time (``send_properties=False``).  Static context: ``parameters``
(``rr.TextDocument``, markdown: parameters, settings, versions, exact poles), ``config`` (the
config text) and ``poles/eigenvalues`` (``rr.Points2D`` at ``(Re, -Im)``: Rerun's 2-D y axis
points down, so the imaginary axis points up on screen) with ``poles/axes``.  A blueprint
(one row per signal topic, then energy, pole map and documents) is sent with the recording.
The ``.rrd`` is *not* byte-deterministic: Rerun stamps row and chunk ids (TUIDs, which embed the
wall-clock time of logging) and gives the blueprint store a random id; the content read back
(entities, timelines, values) is identical from run to run (``rerun rrd compare a.rrd b.rrd``).

Atomicity: both files are written through :func:`studies.output.files.atomic_files`: temporaries
in the target directory, flushed and fsync'ed, renamed over the final names only after *both*
were written completely; on any error the temporaries are removed and files already under the
final names are untouched.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import uuid
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

import model
from model import energy as _energy
from model.parameters import Parameters
from model.simulate import Simulation
from model.statespace import FORMULATIONS, SIGNAL_UNITS

from .files import atomic_files

__all__ = ["write_logs", "Field", "Known", "CATALOGUE", "FIELDS", "TOPICS", "fields_for", "log_fields",
           "log_signals", "time_ns", "recording_id", "APP_ID", "TIMELINE", "METADATA_NAME",
           "POLES_METADATA_NAME", "CONFIG_ATTACHMENT", "CHUNK_SIZE", "MCAP_PROFILE", "mcap_library",
           "rerun_env", "rerun_cli", "RERUN_ANALYTICS_OFF"]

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

_TOPIC_DOC = {
    "/inputs": "Model inputs u = [Voc, T_load], held constant on [t[k], t[k+1]) (zero-order hold).",
    "/battery": "Thevenin battery: capacitor state, terminal voltage, state of charge, current, power.",
    "/motor": "DC-equivalent PMSM drivetrain referred to the motor shaft.",
    "/energy": ("Cumulative energies from t[0], exact for piecewise-constant inputs "
                "(model.energy.energies, Van Loan)."),
    OTHER_TOPIC: "Signals of the simulated system without a catalogue entry (units from model.statespace).",
}
_TOPIC_ROW = {"/inputs": "inputs", "/battery": "battery", "/motor": "motor", OTHER_TOPIC: "signals"}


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
    :mod:`model.energy` and so needs a unified-model formulation; ``description``: text, or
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


def _check_time(t: np.ndarray) -> np.ndarray:
    t = np.asarray(t, float)
    if t.ndim != 1 or t.size < 1 or not np.all(np.isfinite(t)) or t[0] < 0:
        raise ValueError("sim.t: must be a finite 1-D array starting at t >= 0 (MCAP times are unsigned)")
    if t[-1] * 1e9 >= 2.0 ** 63:
        raise ValueError(f"sim.t: {t[-1]} s does not fit in int64 nanoseconds")
    ns = time_ns(t)
    if np.any(np.diff(ns) <= 0):
        raise ValueError("sim.t: two samples round to the same nanosecond; use a step >= 1 ns")
    return ns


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


def _json(obj: Any, **kw) -> str:
    """Deterministic JSON: insertion order kept, floats by ``repr`` (exact round trip), no NaN."""
    return json.dumps(obj, default=_plain, allow_nan=False, ensure_ascii=False, **kw)


def _formulation_text(formulation: str | None) -> str:
    """The formulation as written in the logs (``"none"`` for a system without one)."""
    return "none" if formulation is None else formulation


def recording_id(study: str, formulation: str | None, p: Parameters, settings: Mapping[str, Any]) -> str:
    """Rerun recording id: ``uuid5(URL, "ev-powertrain/<study>/<formulation>?<sha256 of inputs>")``.

    Same study, formulation, parameters and settings give the same id on every run.
    """
    formulation = _formulation_text(formulation)
    digest = hashlib.sha256(_json({"parameters": p.to_mapping(), "settings": settings},
                                  sort_keys=True).encode()).hexdigest()[:16]
    return str(uuid.uuid5(uuid.NAMESPACE_URL, f"ev-powertrain/{study}/{formulation}?{digest}"))


def _versions() -> dict[str, str]:
    import control
    import scipy

    return {"project_version": model.__version__, "numpy_version": np.__version__,
            "scipy_version": scipy.__version__, "control_version": control.__version__}


def _poles_rows(poles: pd.DataFrame | None) -> list[dict[str, Any]] | None:
    if poles is None:
        return None
    missing = [c for c in ("real", "imag", "mode") if c not in poles.columns]
    if missing:
        raise ValueError(f"poles: missing columns {missing} (expected a model.modes table)")
    rows = [{"real": float(r), "imag": float(i), "mode": str(m)}
            for r, i, m in zip(poles["real"], poles["imag"], poles["mode"])]
    if not all(math.isfinite(r["real"]) and math.isfinite(r["imag"]) for r in rows):
        raise ValueError("poles: real and imag must be finite")
    return rows


@dataclass(frozen=True)
class _Log:
    """Everything both writers need, validated once before any file is opened."""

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


def _prepare(sim, p, formulation, study, settings, poles, config_text, extra_metadata) -> _Log:
    if not isinstance(study, str) or not study:
        raise ValueError(f"study = {study!r}: must be a non-empty string")
    if not isinstance(settings, Mapping):
        raise ValueError(f"settings: must be a mapping, got {type(settings).__name__}")
    settings = dict(settings)
    ns = _check_time(sim.t)
    values = log_signals(sim, p, formulation)
    rows = _poles_rows(poles)
    if config_text is not None and not isinstance(config_text, str):
        raise ValueError("config_text: must be a str or None")
    meta = {"study": study, "formulation": _formulation_text(formulation), "parameters": _json(p.to_mapping()),
            "settings": _json(settings), **_versions(), "samples": str(sim.t.size),
            "time_base": "log_time = publish_time = round(t * 1e9): simulated time in ns"}
    for key, value in (extra_metadata or {}).items():
        if not isinstance(key, str) or key in meta:
            raise ValueError(f"extra_metadata: key {key!r} must be a str not among {sorted(meta)}")
        meta[key] = value if isinstance(value, str) else _json(value)
    return _Log(study=study, formulation=formulation, t=np.asarray(sim.t, float), ns=ns,
                fields=fields_for(sim, formulation), values=values, parameters=p.to_mapping(), settings=settings,
                metadata=meta, poles=rows, config_text=config_text,
                recording_id=recording_id(study, formulation, p, settings))


def write_logs(sim: Simulation, p: Parameters, formulation: str | None, study: str, mcap_path, rrd_path,
               settings: Mapping[str, Any], poles: pd.DataFrame | None = None, config_text: str | None = None,
               extra_metadata: Mapping[str, Any] | None = None) -> None:
    """Write ``sim``'s MCAP log to ``mcap_path`` and Rerun recording to ``rrd_path`` (see the module doc).

    Inputs are validated before any file is opened; both files are written to temporaries and
    renamed into place only when both are complete (:func:`studies.output.files.atomic_files`),
    so neither final name ever holds a partial file, and on error any existing files there are
    left as they were.
    """
    mcap_path, rrd_path = Path(mcap_path), Path(rrd_path)
    if mcap_path.resolve() == rrd_path.resolve():
        raise ValueError(f"mcap_path and rrd_path are the same file: {mcap_path}")
    log = _prepare(sim, p, formulation, study, settings, poles, config_text, extra_metadata)
    with atomic_files(mcap_path, rrd_path) as (tmp_mcap, tmp_rrd):
        with open(tmp_mcap, "wb") as f:
            _write_mcap(f, log)
        _write_rrd(tmp_rrd, log)


# The two writers, in their own modules (imported last: they read this module's definitions).
from .mcap_log import _write_mcap, mcap_library  # noqa: E402
from .rerun_log import RERUN_ANALYTICS_OFF, _write_rrd, rerun_cli, rerun_env  # noqa: E402
