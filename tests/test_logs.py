"""Contract tests of the one log writer, :func:`studies.output.logs.write_logs` (MCAP + Rerun).

A 1 s load step (dt = 1 ms, step 0 -> 50 N m at 1/3 s, from equilibrium) on the paper's parameters
is written once per module and read back with each format's own reader: schemas, units, values
(bit for bit), time stamps, indexes, metadata and attachment; the Rerun recording, its blueprint
and static context; ``rerun rrd verify``; determinism; the temp-file-then-rename behaviour.
No viewer is spawned and no port is opened; the rerun CLI runs with XDG_* dirs in a temp dir.
"""

from __future__ import annotations

import json
import os
import pathlib
import re
import shutil
import subprocess
import sys
import warnings

import jsonschema
import numpy as np
import pyarrow as pa
import pytest
from mcap.reader import make_reader
from rerun.chunk import RrdReader

import model
from studies.settings import load_parameters
from studies.output import log_schema, logs

REPO = pathlib.Path(__file__).resolve().parents[1]
PAPER_YAML = REPO / "config" / "paper.yaml"
STUDY = "step_load_test"
FORMULATION = "paper"
# t_step off the 1 ms grid: a non-uniform grid whose breakpoint needs rounding to nanoseconds
SETTINGS = {"T_load_before_Nm": 0.0, "T_load_step_Nm": 50.0, "t_step_s": 1.0 / 3.0, "horizon_s": 1.0,
            "dt_s": 0.001, "start": "equilibrium"}
EXTRA = {"note": "test run", "seed_like": [1, 2.5]}


# ------------------------------------------------------------------------------------ fixtures
@pytest.fixture(scope="module")
def xdg(tmp_path_factory):
    """XDG config/cache/data dirs in a temp dir, for this process and for the rerun CLI."""
    root = tmp_path_factory.mktemp("xdg")
    env = {f"XDG_{k}_HOME": str(root / k.lower()) for k in ("CONFIG", "CACHE", "DATA")}
    with pytest.MonkeyPatch.context() as mp:
        for k, v in env.items():
            mp.setenv(k, v)
        mp.delenv("RERUN", raising=False)
        yield {**os.environ, **env}


@pytest.fixture(scope="module")
def params() -> model.Parameters:
    return load_parameters(PAPER_YAML)


@pytest.fixture(scope="module")
def sim(params) -> model.Simulation:
    sys_ = model.unified(params, FORMULATION, extended=True)
    t = model.time_grid(SETTINGS["horizon_s"], SETTINGS["dt_s"], [SETTINGS["t_step_s"]])
    u = model.step_inputs(t, params.battery.Voc, SETTINGS["T_load_before_Nm"], SETTINGS["T_load_step_Nm"],
                          SETTINGS["t_step_s"])
    x0, _ = model.equilibrium(sys_, u[0], {"SOC": params.initial_state.SOC})
    return model.simulate(sys_, t, u, x0)


@pytest.fixture(scope="module")
def poles(params):
    return model.modes(model.unified(params, FORMULATION))


@pytest.fixture(scope="module")
def config_text() -> str:
    return PAPER_YAML.read_text()


def _write(sim, params, poles, config_text, directory: pathlib.Path) -> tuple[pathlib.Path, pathlib.Path]:
    mcap_path, rrd_path = directory / "logs" / f"{STUDY}.mcap", directory / "logs" / f"{STUDY}.rrd"
    logs.write_logs(sim, params, FORMULATION, STUDY, mcap_path, rrd_path, settings=SETTINGS, poles=poles,
                    config_text=config_text, extra_metadata=EXTRA)
    return mcap_path, rrd_path


@pytest.fixture(scope="module")
def written(xdg, sim, params, poles, config_text, tmp_path_factory):
    """Two independent writes of the same log (to test determinism), in two directories."""
    a = _write(sim, params, poles, config_text, tmp_path_factory.mktemp("run_a"))
    b = _write(sim, params, poles, config_text, tmp_path_factory.mktemp("run_b"))
    return a, b


@pytest.fixture(scope="module")
def expected(sim, params):
    """Every logged field computed here from the simulation and model.analysis.energy, by topic."""
    P = model.analysis.energy.powers(sim, params, FORMULATION)
    E = model.analysis.energy.energies(sim, params, FORMULATION)
    losses = E["E_Rth_J"].to_numpy() + E["E_Rs_J"].to_numpy() + E["E_Ra_J"].to_numpy() + E["E_friction_J"].to_numpy()
    return {
        "/inputs": {"t": sim.t, "Voc": sim.u[:, 0], "T_load": sim.u[:, 1]},
        "/battery": {"t": sim.t, "Vc": sim.x[:, 0], "Vterm": sim["Vterm"], "SOC": sim.x[:, 3], "iL": sim.x[:, 1],
                     "P_battery": P["P_battery_W"].to_numpy()},
        "/motor": {"t": sim.t, "ia": sim.x[:, 1], "wm": sim.x[:, 2], "Te": params.drivetrain.Kt * sim.x[:, 1]},
        "/energy": {"t": sim.t, "E_battery": E["E_battery_J"].to_numpy(), "E_losses": losses,
                    "E_mechanical": E["E_mechanical_J"].to_numpy(), "E_load": E["E_load_J"].to_numpy(),
                    "E_source": E["E_source_J"].to_numpy()},
    }


@pytest.fixture(scope="module")
def stamps(sim) -> list[int]:
    return [round(float(t) * 1e9) for t in sim.t]


def _same_bits(a, b) -> bool:
    a, b = np.ascontiguousarray(a, np.float64), np.ascontiguousarray(b, np.float64)
    return a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.fixture(scope="module")
def mcap_read(written):
    """Everything in the first MCAP file, read with mcap's seeking reader."""
    path = written[0][0]
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        header = reader.get_header()
        summary = reader.get_summary()
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # no deprecated reader arguments
            messages = [(s, c, m) for s, c, m in reader.iter_messages(log_time_order=True)]
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        attachments = list(reader.iter_attachments())
    return {"header": header, "summary": summary, "messages": messages, "metadata": metadata,
            "attachments": attachments}


# ------------------------------------------------------------------------------------ MCAP
def test_mcap_schemas_are_json_schema_with_units_and_messages_validate(mcap_read):
    summary = mcap_read["summary"]
    assert {c.topic for c in summary.channels.values()} == set(logs.TOPICS)
    validators = {}
    for cid, ch in summary.channels.items():
        assert ch.message_encoding == "json"
        schema = summary.schemas[ch.schema_id]
        assert schema.encoding == "jsonschema"
        doc = json.loads(schema.data)
        jsonschema.Draft202012Validator.check_schema(doc)
        assert doc["$schema"] == "https://json-schema.org/draft/2020-12/schema"
        fields = [f for f in logs.log_fields(FORMULATION) if f.topic == ch.topic]
        assert list(doc["properties"]) == ["t"] + [f.name for f in fields]
        assert doc["properties"]["t"]["unit"] == "s"
        for f in fields:
            prop = doc["properties"][f.name]
            assert prop["unit"] == f.unit and f"[{f.unit}]" in prop["description"]
            assert ch.metadata[f"unit.{f.name}"] == f.unit
        validators[cid] = jsonschema.Draft202012Validator(doc)
    for _, ch, msg in mcap_read["messages"]:
        validators[ch.id].validate(json.loads(msg.data))
    # a field's unit must match the project's unit table where the symbol is a model signal
    units = {f.name: f.unit for f in logs.FIELDS}
    for name in ("Vc", "ia", "wm", "SOC", "Voc", "T_load", "Vterm", "Te"):
        assert units[name] == model.core.statespace.SIGNAL_UNITS[name]


def test_mcap_values_timestamps_and_counts_are_exact(mcap_read, expected, stamps, sim):
    n = sim.t.size
    by_topic: dict[str, list] = {t: [] for t in logs.TOPICS}
    for _, ch, msg in mcap_read["messages"]:
        by_topic[ch.topic].append(msg)
    stats = mcap_read["summary"].statistics
    assert stats.message_count == n * len(logs.TOPICS)
    assert stats.message_start_time == stamps[0] and stats.message_end_time == stamps[-1]
    for cid, ch in mcap_read["summary"].channels.items():
        msgs = by_topic[ch.topic]
        assert len(msgs) == n == stats.channel_message_counts[cid]
        assert [m.log_time for m in msgs] == stamps
        assert [m.publish_time for m in msgs] == stamps
        assert [m.sequence for m in msgs] == list(range(n))
        decoded = [json.loads(m.data) for m in msgs]
        for name, want in expected[ch.topic].items():
            got = np.array([d[name] for d in decoded], dtype=np.float64)
            assert _same_bits(got, want), f"{ch.topic}/{name} differs from the simulation"
    assert np.any(expected["/motor"]["ia"] != 0.0)  # the step moved something: not a trivial log


def test_mcap_summary_chunk_indexes_and_seek_by_time(written, mcap_read, stamps, expected):
    summary = mcap_read["summary"]
    assert summary.chunk_indexes, "no chunk index: the file is not seekable by time"
    assert len(summary.chunk_indexes) >= 2  # ~190 kB of messages over 256 KiB-uncompressed chunks
    every_channel = set(summary.channels)
    for ci in summary.chunk_indexes:
        assert ci.compression == "zstd"
        assert set(ci.message_index_offsets) == every_channel  # message indexes written
    assert [ci.message_start_time for ci in summary.chunk_indexes] == sorted(
        ci.message_start_time for ci in summary.chunk_indexes)
    assert len(summary.metadata_indexes) == 2 and len(summary.attachment_indexes) == 1
    k0, k1 = 600, 700
    with open(written[0][0], "rb") as f, warnings.catch_warnings():
        warnings.simplefilter("error")
        got = list(make_reader(f).iter_messages(topics=["/motor"], starting_at=stamps[k0],
                                                ending_before=stamps[k1]))
    assert [m.log_time for _, _, m in got] == stamps[k0:k1]
    assert _same_bits([json.loads(m.data)["wm"] for _, _, m in got], expected["/motor"]["wm"][k0:k1])


def test_mcap_header_metadata_and_attachment(mcap_read, params, config_text, poles):
    import control
    import scipy

    header = mcap_read["header"]
    assert header.profile == logs.MCAP_PROFILE == ""
    assert header.library == logs.mcap_library() and model.__version__ in header.library
    meta = mcap_read["metadata"][logs.METADATA_NAME]
    assert json.loads(meta["parameters"]) == params.to_mapping()
    assert json.loads(meta["settings"]) == SETTINGS
    assert meta["formulation"] == FORMULATION and meta["study"] == STUDY
    assert meta["project_version"] == model.__version__
    assert meta["numpy_version"] == np.__version__
    assert meta["scipy_version"] == scipy.__version__
    assert meta["control_version"] == control.__version__
    assert meta["note"] == "test run" and json.loads(meta["seed_like"]) == [1, 2.5]
    table = json.loads(mcap_read["metadata"][logs.POLES_METADATA_NAME]["table"])
    assert [r["real"] for r in table] == poles["real"].tolist()
    assert [r["imag"] for r in table] == poles["imag"].tolist()
    assert [r["mode"] for r in table] == poles["mode"].tolist()
    (att,) = mcap_read["attachments"]
    assert att.name == logs.CONFIG_ATTACHMENT and att.media_type == "application/yaml"
    assert att.log_time == 0 and att.create_time == 0
    assert att.data == config_text.encode("utf-8")


def test_mcap_bytes_are_identical_across_writes(written):
    (a, _), (b, _) = written
    assert a.read_bytes() == b.read_bytes()


# ------------------------------------------------------------------------------------ Rerun
def _rrd_chunks(path):
    reader = RrdReader(path)
    return reader, list(reader.stream())


def _series(chunks, entity: str) -> tuple[np.ndarray, np.ndarray]:
    """``(ns, values)`` of the temporal Scalars of ``entity``, in time order."""
    ns, vals = [], []
    for c in chunks:
        if c.entity_path == "/" + entity and not c.is_static:
            rb = c.to_record_batch()
            assert rb.column(logs.TIMELINE).type == pa.duration("ns")
            scalars = rb.column("Scalars:scalars")
            assert all(len(v) == 1 for v in scalars.to_pylist())  # one scalar per row
            ns += rb.column(logs.TIMELINE).cast(pa.int64()).to_pylist()
            vals += scalars.flatten().to_pylist()
    order = np.argsort(ns, kind="stable")
    return np.asarray(ns, np.int64)[order], np.asarray(vals, np.float64)[order]


def _static(chunks, entity: str) -> dict:
    out = {}
    for c in chunks:
        if c.entity_path == "/" + entity and c.is_static:
            out.update(c.to_record_batch().to_pydict())
    return out


def test_rrd_recording_values_timestamps_and_styles(written, expected, stamps, params, sim):
    reader, chunks = _rrd_chunks(written[0][1])
    (rec,) = reader.recordings()
    assert rec.application_id == logs.APP_ID
    assert rec.recording_id == logs.recording_id(STUDY, FORMULATION, params, SETTINGS)
    timelines = {name for c in chunks for name in c.timeline_names}
    assert timelines == {logs.TIMELINE}, "a wall-clock or tick timeline slipped in"
    for f in logs.FIELDS:
        ns, vals = _series(chunks, f.entity)
        assert ns.tolist() == stamps, f.entity
        assert _same_bits(vals, expected[f.topic][f.name]), f"{f.entity} differs from the simulation"
        style = _static(chunks, f.entity)
        assert style["SeriesLines:names"] == [[f"{f.name} [{f.unit}]"]]
    assert _static(chunks, "__properties")["RecordingInfo:name"] == [[STUDY]]
    assert "RecordingInfo:start_time" not in _static(chunks, "__properties")


def test_rrd_static_context_parameters_and_pole_map(written, params, poles, config_text):
    _, chunks = _rrd_chunks(written[0][1])
    doc = _static(chunks, "parameters")
    assert doc["TextDocument:media_type"] == [["text/markdown"]]
    text = doc["TextDocument:text"][0][0]
    for section, values in params.to_mapping().items():
        for sym, val in values.items():
            assert re.search(rf"\| {section} \| {sym} \| {re.escape(repr(val))} \|", text), sym
    assert _static(chunks, "config")["TextDocument:text"] == [[config_text]]
    pts = _static(chunks, "poles/eigenvalues")
    positions = np.array(pts["Points2D:positions"][0], dtype=np.float32)
    want = np.column_stack([poles["real"], -poles["imag"]]).astype(np.float32)  # +Im up on screen
    assert np.array_equal(positions, want)
    labels = pts["Points2D:labels"][0]
    assert len(labels) == len(poles) and all(lab.startswith(m + ":") for lab, m in zip(labels, poles["mode"]))
    assert pts["Points2D:show_labels"] == [[True]]


def test_rrd_carries_a_blueprint_with_every_view(written):
    reader, _ = _rrd_chunks(written[0][1])
    (bp,) = reader.blueprints()
    assert bp.application_id == logs.APP_ID
    views = {}
    for c in reader.stream(store=bp):
        d = c.to_record_batch().to_pydict()
        if "ViewBlueprint:space_origin" in d:
            views[d["ViewBlueprint:space_origin"][0][0]] = d["ViewBlueprint:class_identifier"][0][0]
    want = {"/" + f.entity: "TimeSeries" for f in logs.FIELDS if f.topic != "/energy"}
    want.update({"/energy": "TimeSeries", "/poles": "2D", "/parameters": "TextDocument", "/config": "TextDocument"})
    assert views == want


def _rerun_cli(*args, env) -> subprocess.CompletedProcess:
    exe = shutil.which("rerun", path=os.path.dirname(sys.executable)) or shutil.which("rerun")
    if exe is None:
        pytest.skip("no rerun CLI next to this interpreter")
    return subprocess.run([exe, *args], env=env, capture_output=True, text=True, timeout=60)


def test_rrd_verify_and_content_identical_across_writes(written, xdg):
    (_, a), (_, b) = written
    _rerun_cli("analytics", "disable", env=xdg)
    for path in (a, b):
        res = _rerun_cli("rrd", "verify", str(path), env=xdg)
        assert res.returncode == 0, res.stderr
    res = _rerun_cli("rrd", "compare", str(a), str(b), env=xdg)
    assert res.returncode == 0, res.stderr + res.stdout
    # and read back programmatically: the same recording id and the same data
    (_, ca), (_, cb) = _rrd_chunks(a), _rrd_chunks(b)
    assert RrdReader(a).recordings() == RrdReader(b).recordings()
    for f in logs.FIELDS:
        (na, va), (nb, vb) = _series(ca, f.entity), _series(cb, f.entity)
        assert na.tolist() == nb.tolist() and _same_bits(va, vb)


# ------------------------------------------------------------------------------------ atomicity
def _leftovers(directory: pathlib.Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir() if p.name.endswith(".tmp"))


@pytest.mark.parametrize("where", ["mcap", "rrd"])
def test_failure_mid_write_leaves_no_file_and_keeps_old_ones(where, xdg, sim, params, poles, tmp_path,
                                                             monkeypatch):
    import mcap.writer
    import rerun as rr

    calls = {"n": 0}
    partial: dict[str, int] = {}  # temporary files and their sizes at the moment of failure
    target = {"dir": tmp_path}

    def _record_partial():
        partial.update({p.name: p.stat().st_size for p in target["dir"].iterdir() if p.name.endswith(".tmp")})

    if where == "mcap":
        original = mcap.writer.Writer.add_message

        def flaky(self, *a, **kw):
            calls["n"] += 1
            if calls["n"] > 3000:  # well into the data: chunks already on disk
                _record_partial()
                raise OSError("disk full (simulated)")
            return original(self, *a, **kw)

        monkeypatch.setattr(mcap.writer.Writer, "add_message", flaky)
    else:
        original = rr.RecordingStream.send_columns

        def flaky(self, *a, **kw):
            calls["n"] += 1
            if calls["n"] > 5:  # after some entities reached the file
                self.flush()
                _record_partial()
                raise OSError("disk full (simulated)")
            return original(self, *a, **kw)

        monkeypatch.setattr(rr.RecordingStream, "send_columns", flaky)

    fresh = tmp_path / "fresh"
    target["dir"] = fresh
    with pytest.raises(OSError, match="simulated"):
        logs.write_logs(sim, params, FORMULATION, STUDY, fresh / "s.mcap", fresh / "s.rrd", SETTINGS, poles)
    assert not (fresh / "s.mcap").exists() and not (fresh / "s.rrd").exists()
    assert _leftovers(fresh) == []
    # the failing file was half-written under its temporary name
    assert any(f".s.{where}." in name and size > 0 for name, size in partial.items()), partial

    calls["n"] = 0
    old = tmp_path / "old"
    old.mkdir()
    target["dir"] = old
    (old / "s.mcap").write_bytes(b"previous mcap")
    (old / "s.rrd").write_bytes(b"previous rrd")
    with pytest.raises(OSError, match="simulated"):
        logs.write_logs(sim, params, FORMULATION, STUDY, old / "s.mcap", old / "s.rrd", SETTINGS, poles)
    assert (old / "s.mcap").read_bytes() == b"previous mcap"
    assert (old / "s.rrd").read_bytes() == b"previous rrd"
    assert _leftovers(old) == []


def test_bad_inputs_are_rejected_before_any_file(xdg, params, tmp_path):
    sys_ = model.unified(params, FORMULATION)  # not extended: no Vterm, Te
    t = model.time_grid(0.01, 0.001)
    sim = model.simulate(sys_, t, model.step_inputs(t, 400.0, 0.0, 0.0, 1.0),
                         model.initial_state_vector(params, FORMULATION))
    with pytest.raises(ValueError, match="extended=True"):
        logs.write_logs(sim, params, FORMULATION, STUDY, tmp_path / "a.mcap", tmp_path / "a.rrd", {})
    ext = model.simulate(model.unified(params, FORMULATION, extended=True), t, sim.u, sim.x[0])
    with pytest.raises(ValueError, match="formulation"):
        logs.write_logs(ext, params, "nope", STUDY, tmp_path / "a.mcap", tmp_path / "a.rrd", {})
    with pytest.raises(ValueError, match="same file"):
        logs.write_logs(ext, params, FORMULATION, STUDY, tmp_path / "a.log", tmp_path / "a.log", {})
    with pytest.raises(ValueError, match="extra_metadata"):
        logs.write_logs(ext, params, FORMULATION, STUDY, tmp_path / "a.mcap", tmp_path / "a.rrd", {},
                        extra_metadata={"parameters": "clash"})
    assert list(tmp_path.iterdir()) == []


def test_written_files_have_normal_permissions(written):
    for path in written[0]:
        assert path.stat().st_mode & 0o777 == 0o666 & ~_umask()


def _umask() -> int:
    m = os.umask(0o022)
    os.umask(m)
    return m


def test_no_other_module_writes_mcap_or_rerun():
    """Issue 4: every study logs through studies.output.logs.write_logs; no MCAP/Rerun code elsewhere."""
    pattern = re.compile(r"^\s*(import|from)\s+(mcap|rerun)\b", re.M)
    # the writer: logs.py and its two halves, mcap_log.py and rerun_log.py (log_schema.py, the format's
    # definitions, imports neither library)
    writer = {REPO / "studies" / "output" / name for name in ("logs.py", "mcap_log.py", "rerun_log.py")}
    offenders = [str(p.relative_to(REPO)) for d in ("model", "studies") for p in (REPO / d).rglob("*.py")
                 if p not in writer and pattern.search(p.read_text())]
    assert offenders == []


def test_thevenin_formulation_documents_its_own_vc_and_source(xdg, params, tmp_path):
    sys_ = model.unified(params, "thevenin", extended=True)
    t = model.time_grid(0.05, 0.001, [0.01])
    u = model.step_inputs(t, params.battery.Voc, 0.0, 50.0, 0.01)
    sim = model.simulate(sys_, t, u, model.equilibrium(sys_, u[0], {"SOC": 1.0})[0])
    pair = model.modes(model.drivetrain_only(params))  # a complex pair, to check the map's orientation
    logs.write_logs(sim, params, "thevenin", "thevenin_check", tmp_path / "t.mcap", tmp_path / "t.rrd", {},
                    poles=pair)
    with open(tmp_path / "t.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        schemas = {c.topic: json.loads(summary.schemas[c.schema_id].data) for c in summary.channels.values()}
        vc = [json.loads(m.data)["Vc"] for _, _, m in reader.iter_messages(topics=["/battery"])]
    assert "Thevenin formulation" in schemas["/battery"]["properties"]["Vc"]["description"]
    assert "Voc ia" in schemas["/energy"]["properties"]["E_source"]["description"]
    assert _same_bits(vc, sim["Vc"])
    chunks = _rrd_chunks(tmp_path / "t.rrd")[1]
    assert _series(chunks, "battery/Vc")[1].tolist() == sim["Vc"].tolist()
    pts = _static(chunks, "poles/eigenvalues")
    positions = np.array(pts["Points2D:positions"][0], dtype=np.float32)
    assert pair["imag"].iloc[0] > 0 and positions[0, 1] < 0  # +Im drawn up: Rerun's 2-D y axis points down
    assert np.array_equal(positions, np.column_stack([pair["real"], -pair["imag"]]).astype(np.float32))
    assert pts["Points2D:labels"][0][0].endswith("j") and " + " in pts["Points2D:labels"][0][0]


# ------------------------------------------------------------------------------------ other systems
def test_fields_come_from_the_simulations_named_signals(sim):
    """The unified model logs every catalogue entry, in catalogue order; the catalogue drives both
    the MCAP schemas and the Rerun entities."""
    assert logs.fields_for(sim, FORMULATION) == logs.log_fields(FORMULATION) == logs.FIELDS
    assert [k.name for k in logs.CATALOGUE] == [f.name for f in logs.FIELDS]
    assert tuple(dict.fromkeys(f.topic for f in logs.FIELDS)) == logs.TOPICS


def test_a_system_with_other_signals_still_logs(xdg, params, tmp_path):
    """The drivetrain-only model (states ia, wm; inputs Voc, T_load) has no battery, SOC or energy
    fields: its catalogued signals are logged on their topics, the rest on /signals."""
    sys_ = model.drivetrain_only(params)
    t = model.time_grid(0.05, 0.001, [0.01])
    u = model.step_inputs(t, params.battery.Voc, 0.0, 50.0, 0.01)
    sim = model.simulate(sys_, t, u, np.zeros(len(sys_.state_labels)))
    fields = logs.fields_for(sim)
    names = {f.name for f in fields}
    assert {"ia", "wm", "T_load"} <= names and not names & {"Vc", "SOC", "Vterm", "E_battery", "P_battery"}
    others = [f for f in fields if f.topic == logs.OTHER_TOPIC]
    assert {f.name for f in others} == set(_all_names(sim)) - {k.name for k in logs.CATALOGUE} - {"iL"}
    logs.write_logs(sim, params, None, "drivetrain_check", tmp_path / "d.mcap", tmp_path / "d.rrd", {})
    with open(tmp_path / "d.mcap", "rb") as f:
        reader = make_reader(f)
        topics = {c.topic for c in reader.get_summary().channels.values()}
        motor = [json.loads(m.data) for _, _, m in reader.iter_messages(topics=["/motor"])]
    assert topics == {f.topic for f in fields}
    assert _same_bits([m["wm"] for m in motor], sim["wm"])
    chunks = _rrd_chunks(tmp_path / "d.rrd")[1]
    assert _same_bits(_series(chunks, "motor/ia")[1], sim["ia"])
    with pytest.raises(ValueError, match="extended=True"):   # a formulation means: the unified model
        logs.write_logs(sim, params, "paper", "drivetrain_check", tmp_path / "e.mcap", tmp_path / "e.rrd", {})


def _all_names(sim):
    return tuple(dict.fromkeys(sim.inputs + sim.outputs + sim.states))


@pytest.mark.pipeline          # slow lane: a real interpreter, ~3 s
def test_importing_the_output_layer_leaves_the_umask_alone():
    """The writers compute permissions at write time; nothing changes process state at import."""
    code = ("import os, sys; os.umask(0o027); import studies.output, studies.output.logs, studies.output.files; "
            "m = os.umask(0); sys.exit(0 if m == 0o027 else 1)")
    proc = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "os.umask(" not in (REPO / "studies" / "output" / "files.py").read_text()


# ------------------------------------------------------------------------------------ the user's home
_HOME_SCRIPT = r"""
import sys
import model
from studies.settings import load_parameters
from studies.output import logs

p = load_parameters("config/paper.yaml")
sys_ = model.unified(p, "paper", extended=True)
t = model.time_grid(0.2, 0.001, [0.05])
u = model.step_inputs(t, p.battery.Voc, 0.0, 50.0, 0.05)
sim = model.simulate(sys_, t, u, model.equilibrium(sys_, u[0], {"SOC": 1.0})[0])
out = sys.argv[1]
logs.write_logs(sim, p, "paper", "home_check", out + "/h.mcap", out + "/h.rrd", {"note": "home"})
res = logs.rerun_cli("rrd", "verify", out + "/h.rrd")
sys.stdout.write(res.stdout + res.stderr)
sys.exit(res.returncode)
"""


def _empty_home_env(home: pathlib.Path) -> dict:
    """This environment with ``HOME`` an empty directory and no XDG/rerun overrides, so anything
    written "to the user's home" lands in ``home``.

    Except matplotlib's: python-control imports matplotlib, which creates ``~/.config/matplotlib``
    and its font cache ``~/.cache/matplotlib`` in every process that imports ``model`` (a
    library's standard per-user cache, not rerun's); ``MPLCONFIGDIR`` outside HOME keeps it out
    of this check."""
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("XDG_", "RERUN", "FORCE_RERUN")) and k not in ("CI", "MPLCONFIGDIR")}
    env.update(HOME=str(home), MPLBACKEND="Agg", MPLCONFIGDIR=str(home.parent / "mplconfig"))
    home.mkdir()
    return env


@pytest.mark.pipeline          # slow lane: a real interpreter, ~3 s
def test_log_write_and_rrd_verify_write_nothing_into_home(tmp_path):
    """Issue 10: a log write (the Rerun SDK's file sink) and the project's ``rerun rrd verify``
    (:func:`studies.output.logs.rerun_cli`, analytics off) leave an empty HOME empty and print
    no analytics banner."""
    home, out = tmp_path / "home", tmp_path / "out"
    out.mkdir()
    proc = subprocess.run([sys.executable, "-c", _HOME_SCRIPT, str(out)], cwd=REPO, env=_empty_home_env(home),
                          capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "1 file verified without error" in proc.stdout
    assert "Welcome to Rerun" not in proc.stdout + proc.stderr and "analytics" not in proc.stdout.lower()
    assert sorted(str(p.relative_to(home)) for p in home.rglob("*")) == []
    assert (out / "h.rrd").stat().st_size > 0 and (out / "h.mcap").stat().st_size > 0


def test_the_plain_rerun_cli_would_write_into_home(tmp_path):
    """The control for the test above: the same CLI call without :func:`logs.rerun_env` writes
    its analytics config and data under HOME and prints the banner, so an empty HOME above means
    the analytics switch worked, not that the CLI never touches HOME."""
    import rerun_cli

    rrd = tmp_path / "r.rrd"
    home = tmp_path / "home"
    env = _empty_home_env(home)
    exe = pathlib.Path(rerun_cli.__file__).with_name("rerun")
    if not exe.is_file():
        pytest.skip("no rerun CLI bundled with rerun-sdk")
    import rerun as rr

    rec = rr.RecordingStream("home_control", recording_id="home_control", send_properties=False)
    rec.save(rrd)
    rec.log("x", rr.Scalars(1.0))
    rec.flush()
    rec.disconnect()
    proc = subprocess.run([str(exe), "rrd", "verify", str(rrd)], env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    written = sorted(str(p.relative_to(home)) for p in home.rglob("*") if p.is_file())
    assert ".config/rerun/analytics.json" in written, written
    assert "Welcome to Rerun" in proc.stdout + proc.stderr


# ------------------------------------------------------------------------------------ fast MCAP path
def _reference_mcap(log) -> bytes:
    """The MCAP stream as the writer built it before it encoded messages through templates: one
    ``json.dumps`` of a dict per message, ``Writer.add_message`` with keywords (the oracle)."""
    import io

    from mcap.writer import CompressionType, IndexType, Writer

    from studies.output import mcap_log

    f = io.BytesIO()
    writer = Writer(f, chunk_size=logs.CHUNK_SIZE, compression=CompressionType.ZSTD, index_types=IndexType.ALL)
    writer.start(profile=logs.MCAP_PROFILE, library=mcap_log.mcap_library())
    channels = []
    for topic in dict.fromkeys(fl.topic for fl in log.fields):
        fields = tuple(fl for fl in log.fields if fl.topic == topic)
        schema_id = writer.register_schema(name=f"ev_powertrain{topic.replace('/', '.')}", encoding="jsonschema",
                                           data=log_schema.to_json(mcap_log._schema(topic, fields),
                                                                   separators=(",", ":")).encode())
        meta = {"formulation": log_schema.formulation_text(log.formulation), "study": log.study, "unit.t": "s",
                **{f"unit.{fl.name}": fl.unit for fl in fields}}
        cid = writer.register_channel(topic=topic, message_encoding="json", schema_id=schema_id, metadata=meta)
        columns = [("t", log.t.tolist())] + [(fl.name, log.values[(topic, fl.name)].tolist()) for fl in fields]
        channels.append((cid, columns))
    for k, stamp in enumerate(log.ns.tolist()):
        for cid, columns in channels:
            data = log_schema.to_json({name: col[k] for name, col in columns}, separators=(",", ":")).encode()
            writer.add_message(channel_id=cid, log_time=stamp, publish_time=stamp, sequence=k, data=data)
    writer.add_metadata(logs.METADATA_NAME, log.metadata)
    if log.poles is not None:
        writer.add_metadata(logs.POLES_METADATA_NAME, {"columns": "real [1/s], imag [rad/s], mode",
                                                       "table": log_schema.to_json(log.poles)})
    if log.config_text is not None:
        writer.add_attachment(create_time=0, log_time=0, name=logs.CONFIG_ATTACHMENT,
                              media_type=logs.CONFIG_MEDIA_TYPE, data=log.config_text.encode("utf-8"))
    writer.finish()
    return f.getvalue()


def test_mcap_bytes_equal_the_json_dumps_writer(sim, params, poles, config_text):
    """The templated message encoding writes exactly the bytes of one ``json.dumps`` per message."""
    import io

    from studies.output import mcap_log

    log = logs._prepare(sim, params, FORMULATION, STUDY, SETTINGS, poles, config_text, EXTRA)
    f = io.BytesIO()
    mcap_log.write_mcap(f, log)
    assert f.getvalue() == _reference_mcap(log)


@pytest.mark.parametrize("value", [0.0, -0.0, 1.0, -1.5e-300, 5e-324, 1.7976931348623157e308, 0.1 + 0.2,
                                   400.0, 1e16, 123456789.123, -2.5e-7])
def test_message_template_is_json_dumps_for_finite_floats(value):
    from studies.output import mcap_log

    names = ["t", "Voc", "a%b", "é"]
    row = (value, -value, value / 3, value * 0.7)
    assert mcap_log._message_template(names) % row == json.dumps(dict(zip(names, row)), separators=(",", ":"),
                                                                    ensure_ascii=False, allow_nan=False)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_mcap_writer_refuses_non_finite_values_like_json(sim, params, bad):
    import dataclasses
    import io

    from studies.output import mcap_log

    log = logs._prepare(sim, params, FORMULATION, STUDY, SETTINGS, None, None, None)
    values = dict(log.values)
    values[("/motor", "wm")] = values[("/motor", "wm")].copy()
    values[("/motor", "wm")][3] = bad
    with pytest.raises(ValueError, match="Out of range float values are not JSON compliant: /motor field 'wm'"):
        mcap_log.write_mcap(io.BytesIO(), dataclasses.replace(log, values=values))
