"""The Rerun half of the log writer (:func:`studies.output.logs.write_logs` calls it): the recording,
its blueprint, the parameters document and pole map; and the ``rerun`` command line with analytics
off.  Format details: the docstring of :mod:`studies.output.logs`.

It imports the format's definitions from the leaf module :mod:`studies.output.log_schema` (never
from :mod:`studies.output.logs`, which imports this module): no import cycle."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from model.core.parameters import UNITS

from .log_schema import APP_ID, TIMELINE, TOPIC_ROW, LogRecord, to_json


def _markdown(log: LogRecord) -> str:
    m = log.metadata
    lines = [f"# {log.study}", "",
             (f"Unified EV powertrain model, **{log.formulation}** formulation; " if log.formulation is not None
              else "Simulated system (no unified-model formulation); ") + f"{m['samples']} samples, "
             f"t = {float(log.t[0])!r} ... {float(log.t[-1])!r} s (timeline `{TIMELINE}`).", "",
             f"Project {m['project_version']}; numpy {m['numpy_version']}, scipy {m['scipy_version']}, "
             f"control {m['control_version']}.", "",
             "## Parameters", "", "| section | symbol | value | unit |", "| --- | --- | --- | --- |"]
    for section, values in log.parameters.items():
        for sym, val in values.items():
            lines.append(f"| {section} | {sym} | {val!r} | {UNITS.get(sym, '')} |")
    lines += ["", "## Settings", "", "```json", to_json(log.settings, indent=2), "```"]
    if log.poles is not None:
        lines += ["", "## Poles", "", "| real [1/s] | imag [rad/s] | mode |", "| --- | --- | --- |"]
        lines += [f"| {r['real']!r} | {r['imag']!r} | {r['mode']} |" for r in log.poles]
    extra = {k: v for k, v in m.items() if k not in ("study", "formulation", "parameters", "settings",
                                                       "samples", "time_base") and not k.endswith("_version")}
    if extra:
        lines += ["", "## Metadata", "", "| key | value |", "| --- | --- |"]
        lines += [f"| {k} | {v} |" for k, v in extra.items()]
    return "\n".join(lines) + "\n"


def _pole_label(r: dict[str, Any]) -> str:
    if r["imag"] == 0:
        return f"{r['mode']}: {r['real']:.6g}"
    sign = "+" if r["imag"] > 0 else "-"
    return f"{r['mode']}: {r['real']:.6g} {sign} {abs(r['imag']):.6g}j"


def _pole_bounds(rows: list[dict[str, Any]]) -> tuple[list[float], list[float]]:
    span = max([abs(r["real"]) for r in rows] + [abs(r["imag"]) for r in rows] + [1e-9]) * 1.15
    return [-span, 0.15 * span], [-0.6 * span, 0.6 * span]


def _blueprint(log: LogRecord):
    import rerun.blueprint as rrb

    def row(topic: str, name: str):
        return rrb.Horizontal(*[rrb.TimeSeriesView(origin=f"/{f.entity}", name=f.label)
                                for f in log.fields if f.topic == topic], name=name)

    topics = list(dict.fromkeys(f.topic for f in log.fields))
    bottom = [rrb.TimeSeriesView(origin="/energy", name="energy [J] (cumulative)")] if "/energy" in topics else []
    if log.poles is not None:
        x_range, y_range = _pole_bounds(log.poles)
        bottom.append(rrb.Spatial2DView(origin="/poles", name="poles (s-plane, up = +Im)",
                                        visual_bounds=rrb.VisualBounds2D(x_range=x_range, y_range=y_range)))
    docs = [rrb.TextDocumentView(origin="/parameters", name="parameters")]
    if log.config_text is not None:
        docs.append(rrb.TextDocumentView(origin="/config", name="config"))
    bottom.append(rrb.Tabs(*docs, name="documents"))
    rows = [row(t, TOPIC_ROW.get(t, t.strip("/"))) for t in topics if t != "/energy"]
    return rrb.Blueprint(
        rrb.Vertical(*rows, rrb.Horizontal(*bottom, name="energy, poles, parameters")),
        rrb.TimePanel(timeline=TIMELINE),
        auto_layout=False, auto_views=False, collapse_panels=False,
    )


def write_rrd(path: Path, log: LogRecord) -> None:
    """Write the Rerun recording to ``path`` (a file that may exist and is overwritten)."""
    import rerun as rr

    rec = rr.RecordingStream(APP_ID, recording_id=log.recording_id, send_properties=False)
    if not rec.is_enabled():
        raise RuntimeError("Rerun logging is disabled (RERUN=off?): cannot write the .rrd log")
    rec.save(path)  # before any logging: everything below goes to the file
    try:
        rec.send_recording_name(log.study)
        rec.send_blueprint(_blueprint(log), make_active=True, make_default=True)
        times = rr.TimeColumn(TIMELINE, duration=log.ns.astype("timedelta64[ns]"))
        for f in log.fields:
            rec.log(f.entity, rr.SeriesLines(names=[f.label], colors=[f.color], widths=[1.5]), static=True,
                    strict=True)
            rec.send_columns(f.entity, indexes=[times],
                             columns=rr.Scalars.columns(scalars=log.values[(f.topic, f.name)]), strict=True)
        rec.log("parameters", rr.TextDocument(_markdown(log), media_type=rr.MediaType.MARKDOWN), static=True,
                strict=True)
        if log.config_text is not None:
            rec.log("config", rr.TextDocument(log.config_text, media_type=rr.MediaType.TEXT), static=True,
                    strict=True)
        if log.poles is not None:
            rows = log.poles
            rec.log("poles/eigenvalues",
                    rr.Points2D([[r["real"], 0.0 - r["imag"]] for r in rows], labels=[_pole_label(r) for r in rows],
                                radii=rr.Radius.ui_points(5.0), colors=[(214, 39, 40)], show_labels=True),
                    static=True, strict=True)
            (x0, x1), (y0, y1) = _pole_bounds(rows)
            rec.log("poles/axes", rr.LineStrips2D([[[x0, 0.0], [x1, 0.0]], [[0.0, y0], [0.0, y1]]],
                                                  labels=["Re [1/s]", "Im [rad/s]"], colors=[(128, 128, 128)],
                                                  radii=rr.Radius.ui_points(0.5)), static=True, strict=True)
        rec.flush()
    finally:
        rec.disconnect()  # finalises the file sink (footer) and closes the file
    if os.path.getsize(path) == 0:
        raise RuntimeError(f"{path}: Rerun wrote nothing")


# ------------------------------------------------------------------------------------ rerun CLI
#: Environment for the project's calls of the ``rerun`` CLI.  Its first run otherwise writes
#: ``~/.config/rerun/analytics.json`` and ``~/.local/share/rerun/analytics/`` and prints an
#: analytics banner.  rerun 0.41 turns its analytics off when ``CI`` is set (to any value) unless
#: ``FORCE_RERUN_ANALYTICS`` is set (checked here: the strings ``FORCE_RERUN_ANALYTICS`` and ``CI``
#: / ``on CI`` in the bundled binary, and a run with an empty ``HOME`` that leaves it empty and
#: prints no banner; ``tests/test_logs.py``).  ``CI`` only goes into the CLI's environment, never
#: into this process's, where other libraries read it.  The SDK's file sink (``write_rrd``) reads
#: and writes no analytics state (same test).
RERUN_ANALYTICS_OFF = {"CI": "1"}


def rerun_env(base: Mapping[str, str] | None = None) -> dict[str, str]:
    """``base`` (default ``os.environ``) with Rerun's analytics off (:data:`RERUN_ANALYTICS_OFF`)."""
    env = dict(os.environ if base is None else base)
    env.pop("FORCE_RERUN_ANALYTICS", None)
    env.update(RERUN_ANALYTICS_OFF)
    return env


def rerun_cli(*args: str, env: Mapping[str, str] | None = None, timeout: float = 120):
    """Run the ``rerun`` CLI bundled with rerun-sdk (``rerun_cli/rerun``), analytics off
    (:func:`rerun_env`), e.g. ``rerun_cli("rrd", "verify", path)``; returns the CompletedProcess
    (text, captured).  The binary is called directly: ``python -m rerun_cli`` drops its exit code
    (its ``__main__`` calls ``main()`` without ``sys.exit``)."""
    import subprocess

    import rerun_cli as _cli

    exe = Path(_cli.__file__).with_name("rerun")
    if not exe.is_file():
        raise FileNotFoundError(f"{exe}: the rerun CLI is not bundled with this rerun-sdk")
    return subprocess.run([str(exe), *args], env=rerun_env(env), capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL)


# ------------------------------------------------------------------------------------------ files
