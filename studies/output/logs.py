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
``poles``        optional :func:`model.analysis.modes` table (columns ``real``, ``imag``, ``mode``) for the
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

Layout: the format's definitions (names, fields, catalogue, values, JSON text, the validated
:class:`~studies.output.log_schema.LogRecord`) are the leaf module :mod:`studies.output.log_schema`;
the MCAP half is :mod:`studies.output.mcap_log`, the Rerun half :mod:`studies.output.rerun_log`,
each importing the schema only; this module validates the inputs into a record, writes both files
through the two halves and re-exports the public names of all three (``logs.CATALOGUE``,
``logs.rerun_cli``, ...).  The imports go one way (logs -> mcap_log, rerun_log -> log_schema),
with no cycle.

Atomicity: both files are written through :func:`studies.output.files.atomic_files`: temporaries
in the target directory, flushed and fsync'ed, renamed over the final names only after *both*
were written completely; on any error the temporaries are removed and files already under the
final names are untouched.
"""

from __future__ import annotations

import hashlib
import math
import uuid
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

import model
from model.core.parameters import Parameters
from model.core.simulate import Simulation

from .files import atomic_files
from .log_schema import (APP_ID, CATALOGUE, CHUNK_SIZE, CONFIG_ATTACHMENT, CONFIG_MEDIA_TYPE, FIELDS, LOSS_TERMS,
                         MCAP_PROFILE, METADATA_NAME, OTHER_TOPIC, POLES_METADATA_NAME, TIMELINE, TOPICS, Field, Known,
                         LogRecord, fields_for, formulation_text, log_fields, log_signals, time_ns, to_json)
from .mcap_log import mcap_library, write_mcap
from .rerun_log import RERUN_ANALYTICS_OFF, rerun_cli, rerun_env, write_rrd

__all__ = ["write_logs", "Field", "Known", "CATALOGUE", "FIELDS", "TOPICS", "fields_for", "log_fields",
           "log_signals", "time_ns", "recording_id", "APP_ID", "TIMELINE", "METADATA_NAME",
           "POLES_METADATA_NAME", "CONFIG_ATTACHMENT", "CHUNK_SIZE", "MCAP_PROFILE", "mcap_library",
           "rerun_env", "rerun_cli", "RERUN_ANALYTICS_OFF", "CONFIG_MEDIA_TYPE", "OTHER_TOPIC", "LOSS_TERMS"]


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


def recording_id(study: str, formulation: str | None, p: Parameters, settings: Mapping[str, Any]) -> str:
    """Rerun recording id: ``uuid5(URL, "ev-powertrain/<study>/<formulation>?<sha256 of inputs>")``.

    Same study, formulation, parameters and settings give the same id on every run.
    """
    formulation = formulation_text(formulation)
    digest = hashlib.sha256(to_json({"parameters": p.to_mapping(), "settings": settings},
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
        raise ValueError(f"poles: missing columns {missing} (expected a model.analysis.modes table)")
    rows = [{"real": float(r), "imag": float(i), "mode": str(m)}
            for r, i, m in zip(poles["real"], poles["imag"], poles["mode"])]
    if not all(math.isfinite(r["real"]) and math.isfinite(r["imag"]) for r in rows):
        raise ValueError("poles: real and imag must be finite")
    return rows


def _prepare(sim, p, formulation, study, settings, poles, config_text, extra_metadata) -> LogRecord:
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
    meta = {"study": study, "formulation": formulation_text(formulation), "parameters": to_json(p.to_mapping()),
            "settings": to_json(settings), **_versions(), "samples": str(sim.t.size),
            "time_base": "log_time = publish_time = round(t * 1e9): simulated time in ns"}
    for key, value in (extra_metadata or {}).items():
        if not isinstance(key, str) or key in meta:
            raise ValueError(f"extra_metadata: key {key!r} must be a str not among {sorted(meta)}")
        meta[key] = value if isinstance(value, str) else to_json(value)
    return LogRecord(study=study, formulation=formulation, t=np.asarray(sim.t, float), ns=ns,
                     fields=fields_for(sim, formulation), values=values, parameters=p.to_mapping(),
                     settings=settings, metadata=meta, poles=rows, config_text=config_text,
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
            write_mcap(f, log)
        write_rrd(tmp_rrd, log)
