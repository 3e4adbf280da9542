"""A recorded demo run, checked the way its users will open it: an independent MCAP reader and
protobuf decoder, Foxglove's rules, the README's analysis example, Parquet export and video."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from google.protobuf import descriptor_pb2
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from vaeloco import log
from vaeloco.launcher import free_port

ROBOT = "anymal_b"
DURATION_S = 6.0
README = Path(__file__).resolve().parents[2] / "README.md"


@pytest.fixture(scope="module")
def demo_log(tmp_path_factory) -> Path:
    """The demo (VAE planner, monitor, scenario, every service a process), 6 s in lockstep."""
    out_dir = tmp_path_factory.mktemp("runs")
    done = subprocess.run(
        [sys.executable, "-m", "vaeloco.cli", "--log-level", "WARNING", "up", "--robot", ROBOT,
         "--lockstep", "--duration", str(DURATION_S), "--record", str(out_dir), "--port",
         str(free_port())], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    match = re.search(r"^MCAP: (.+)$", done.stdout, re.MULTILINE)
    assert match, done.stdout
    return Path(match.group(1))


def test_every_message_decodes_with_an_independent_reader(demo_log: Path) -> None:
    """Foxglove's own MCAP reader and protobuf decoder; JSON channels against their schema."""
    decoded = 0
    protobuf = DecoderFactory()
    decoders: dict[int, object] = {}
    with open(demo_log, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if channel.message_encoding == "protobuf":
                if channel.id not in decoders:
                    decoders[channel.id] = protobuf.decoder_for("protobuf", schema)
                proto = decoders[channel.id](message.data)
                assert proto.DESCRIPTOR.full_name == schema.name
            else:
                assert channel.message_encoding == "json"
                jsonschema.validate(json.loads(message.data), json.loads(schema.data))
            decoded += 1
    assert decoded == summary.statistics.message_count > DURATION_S * 400 * 4
    raw = [c.topic for c in summary.channels.values()
           if summary.schemas[c.schema_id].name == "vaeloco.Raw"]
    assert not raw, f"undecodable payloads recorded on {raw}"


def _nested_arrays(message: descriptor_pb2.DescriptorProto,
                   types: dict[str, descriptor_pb2.DescriptorProto], path: str = "") -> list[str]:
    """Repeated fields inside repeated messages (arrays of arrays) under ``message``."""
    out = []
    for field in message.field:
        if field.type != field.TYPE_MESSAGE:
            continue
        inner = types[field.type_name.lstrip(".")]
        if field.label == field.LABEL_REPEATED and any(
                f.label == f.LABEL_REPEATED for f in inner.field):
            out.append(f"{path}{field.name}")
        out += _nested_arrays(inner, types, f"{path}{field.name}.")
    return out


def test_the_log_follows_foxglove_rules(demo_log: Path) -> None:
    with open(demo_log, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        sequences: dict[str, list[int]] = {}
        sender_time_differs = 0
        for _, channel, message in reader.iter_messages(log_time_order=False):
            sequences.setdefault(channel.topic, []).append(message.sequence)
            sender_time_differs += message.publish_time != message.log_time
    for schema in summary.schemas.values():
        if not schema.name.startswith("vaeloco."):
            continue
        assert schema.encoding == "protobuf"
        files = descriptor_pb2.FileDescriptorSet.FromString(schema.data).file
        types = {f"{file.package}.{m.name}": m for file in files for m in file.message_type}
        top = types[schema.name]
        assert not _nested_arrays(top, types), schema.name
        fields = {field.name: field for field in top.field}
        assert "t" not in fields  # a time is a Timestamp, never seconds as a float
        if "k" in fields:
            assert fields["timestamp"].type_name == ".google.protobuf.Timestamp", schema.name
    # One sequence per sender that never restarts (the plan's too, across stand -> vae).
    for topic in (f"vaeloco/{ROBOT}/sim/state", f"vaeloco/{ROBOT}/planner/plan",
                  f"vaeloco/{ROBOT}/wbc/command", f"vaeloco/{ROBOT}/planner/latent"):
        seq = sequences[topic]
        assert all(b > a for a, b in zip(seq, seq[1:], strict=False)), topic
    assert sender_time_differs > 0.9 * summary.statistics.message_count  # the sender's clock
    run = log.load(demo_log, topics=["/robot_description", "/tf"])
    urdf = ET.fromstring(run.channels["/robot_description"]["data"][0])
    links = {link.get("name") for link in urdf.iter("link")}
    parents = {t["child_frame_id"]: t["parent_frame_id"]
               for transforms in run.channels["/tf"]["transforms"] for t in transforms}
    for link in links:  # every link hangs from the world through the recorded frames
        frame, hops = link, 0
        while frame != "world":
            assert frame in parents, f"{link}: no transform to {frame}"
            frame, hops = parents[frame], hops + 1
            assert hops < 20
    tf_times = run.channels["/tf"].log_time_ns
    assert len(tf_times) >= 0.95 * 50 * DURATION_S  # 50 Hz of robot time


def test_the_readmes_analysis_example_runs(demo_log: Path, tmp_path: Path) -> None:
    text = README.read_text()
    block = re.search(r"## Analysing a run.*?```python\n(.*?)```", text, re.DOTALL)
    assert block, "README has no analysis example"
    code = block.group(1)
    assert len(code.strip().splitlines()) <= 12
    (tmp_path / "runs").mkdir()
    os.symlink(demo_log, tmp_path / "runs" / demo_log.name)
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert re.search(r"\d+ states over 6\.0 s", done.stdout), done.stdout


def test_every_channel_exports_to_parquet(demo_log: Path, tmp_path: Path) -> None:
    import pyarrow.parquet as pq

    done = subprocess.run([sys.executable, "-m", "vaeloco.cli", "log", "export", str(demo_log),
                           "--parquet", str(tmp_path)], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    table = pq.read_table(tmp_path / "sim_state.parquet")
    states = log.load(demo_log, topics=["sim/state"])["sim/state"]
    assert table.num_rows == len(states)
    assert table.column("q[11]").to_pylist() == pytest.approx(states["q"][:, 11].tolist())
    assert (tmp_path / "planner_plan_horizon.parquet").exists()


def test_the_run_is_filmed_from_its_log(demo_log: Path, tmp_path: Path) -> None:
    import av

    out = tmp_path / "run.mp4"
    done = subprocess.run([sys.executable, "-m", "vaeloco.cli", "report", str(demo_log), "--out",
                           str(tmp_path / "report"), "--video", str(out), "--fps", "10"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    with av.open(str(out)) as container:
        images = [frame.to_ndarray(format="rgb24") for frame in container.decode(video=0)]
    assert len(images) == round(DURATION_S * 10) + 1 or len(images) == round(DURATION_S * 10)
    assert images[0].shape == (480, 640, 3)
    assert images[0].std() > 10  # a picture, not a blank frame
    assert np.abs(images[-1].astype(int) - images[0].astype(int)).mean() > 1  # it moved


def test_the_foxglove_layout_shows_channels_the_log_has(demo_log: Path) -> None:
    layout = json.loads((README.parent / "foxglove" / "vaeloco.json").read_text())
    run = log.load(demo_log)
    panels = layout["configById"]
    for name, config in panels.items():
        for entry in config.get("paths", []):
            match = re.match(r'^(?:"([^"]+)"|(/[^.{]+))(\{[^}]*\})?\.([A-Za-z_]+)', entry["value"])
            assert match, entry["value"]
            topic = match.group(1) or match.group(2)
            assert topic in run.channels, f"{name}: {topic} not in the log"
            assert match.group(4) in run.channels[topic].fields, f"{name}: {entry['value']}"
    urdf_layers = [layer for layer in panels["3D!robot"]["layers"].values()
                   if layer["layerId"] == "foxglove.Urdf"]
    assert urdf_layers[0]["topic"] in run.channels
    assert set(panels["3D!robot"]["topics"]) <= set(run.channels)
    assert {"3D!robot", "StateTransitions!gait", "Plot!elbo", "Plot!swing"} <= set(panels)
