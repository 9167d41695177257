"""The MCAP half of the log writer (:func:`studies.output.logs.write_logs` calls it): JSON-schema
channels by topic, simulated-time stamps, metadata, the config attachment, chunk and summary indexes.
Format details: the docstring of :mod:`studies.output.logs`.

It imports the format's definitions from the leaf module :mod:`studies.output.log_schema` (never
from :mod:`studies.output.logs`, which imports this module): no import cycle."""

from __future__ import annotations

import json

import numpy as np

import model

from .log_schema import (CHUNK_SIZE, CONFIG_ATTACHMENT, CONFIG_MEDIA_TYPE, JSON_SCHEMA_DIALECT, MCAP_PROFILE,
                         METADATA_NAME, POLES_METADATA_NAME, TOPIC_DOC, Field, LogRecord, formulation_text, to_json)


def mcap_library() -> str:
    """The MCAP header's library string: fixed for a given project and mcap version."""
    import mcap

    return f"ev-powertrain-study {model.__version__} (studies.output.logs); mcap-python {mcap.__version__}"


def _schema(topic: str, fields: tuple[Field, ...]) -> dict:
    props = {"t": {"type": "number", "description": "simulated time (sample time t[k])", "unit": "s"}}
    for f in fields:
        props[f.name] = {"type": "number", "description": f"{f.description} [{f.unit}]", "unit": f.unit}
    return {
        "$schema": JSON_SCHEMA_DIALECT,
        "title": f"ev_powertrain{topic.replace('/', '.')}",
        "description": TOPIC_DOC[topic],
        "type": "object",
        "properties": props,
        "required": list(props),
        "additionalProperties": False,
    }


def _message_template(names: list[str]) -> str:
    """``%``-template of one message: ``{"t":%r,...}`` with the keys as ``json.dumps`` writes them.

    ``json.dumps`` writes a finite Python float as ``float.__repr__`` (the shortest text that reads
    back exactly), so ``template % floats`` is byte for byte ``json.dumps(dict, separators=(",", ":"))``
    for finite values, without building a dict and running the encoder per message.
    """
    keys = (json.dumps(name, ensure_ascii=False).replace("%", "%%") for name in names)
    return "{" + ",".join(f"{key}:%r" for key in keys) + "}"


def _finite_columns(topic: str, columns: list[tuple[str, np.ndarray]]) -> None:
    """Refuse NaN and inf up front, as ``json.dumps(..., allow_nan=False)`` refused them per message."""
    for name, values in columns:
        if not np.all(np.isfinite(values)):
            raise ValueError(f"Out of range float values are not JSON compliant: {topic} field {name!r} "
                             "has a NaN or an infinity")


def write_mcap(f, log: LogRecord) -> None:
    """Write the MCAP stream to the open binary file ``f``."""
    from mcap.writer import CompressionType, IndexType, Writer

    writer = Writer(f, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD, index_types=IndexType.ALL)
    writer.start(profile=MCAP_PROFILE, library=mcap_library())
    channels = []
    for topic in dict.fromkeys(fl.topic for fl in log.fields):
        fields = tuple(fl for fl in log.fields if fl.topic == topic)
        schema_id = writer.register_schema(name=f"ev_powertrain{topic.replace('/', '.')}", encoding="jsonschema",
                                           data=to_json(_schema(topic, fields), separators=(",", ":")).encode())
        meta = {"formulation": formulation_text(log.formulation), "study": log.study, "unit.t": "s",
                **{f"unit.{fl.name}": fl.unit for fl in fields}}
        cid = writer.register_channel(topic=topic, message_encoding="json", schema_id=schema_id, metadata=meta)
        columns = [("t", np.asarray(log.t, np.float64))] + [(fl.name, log.values[(topic, fl.name)]) for fl in fields]
        _finite_columns(topic, columns)
        template = _message_template([name for name, _ in columns])
        # one JSON text per sample: the template filled with the samples' Python floats (repr)
        rows = zip(*(values.tolist() for _, values in columns))
        channels.append((cid, [(template % row).encode() for row in rows]))
    add = writer.add_message
    for k, stamp in enumerate(log.ns.tolist()):
        for cid, messages in channels:
            add(cid, stamp, messages[k], stamp, k)
    writer.add_metadata(METADATA_NAME, log.metadata)
    if log.poles is not None:
        writer.add_metadata(POLES_METADATA_NAME, {"columns": "real [1/s], imag [rad/s], mode",
                                                  "table": to_json(log.poles)})
    if log.config_text is not None:
        writer.add_attachment(create_time=0, log_time=0, name=CONFIG_ATTACHMENT, media_type=CONFIG_MEDIA_TYPE,
                              data=log.config_text.encode("utf-8"))
    writer.finish()
