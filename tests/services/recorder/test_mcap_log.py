"""MCAP files: JSON + jsonschema channels Foxglove reads, nothing lost, repairable when killed."""

import json

import numpy as np
import pytest
from mcap.reader import make_reader

from vaeloco.services.recorder.log_tools import load_states, recover, summarize
from vaeloco.services.recorder.mcap_log import RAW_SCHEMA, McapLogWriter
from vaeloco.shared.messages import GaitParams, RobotState, encode

KEY = "vaeloco/anymal_b/sim/state"


def state(k: int) -> RobotState:
    z = np.zeros
    return RobotState(k=k, t=k / 400, seq=k, base_pos_world=np.array([0.0, 0.0, 0.5]),
                      base_quat_world=np.array([1.0, 0, 0, 0]), base_twist_base=z(6),
                      q=np.full(12, 0.01 * k), qd=z(12), tau=z(12), foot_pos_base=z(12),
                      foot_force_world=z(12), contact=np.ones(4))


def write_states(path, n: int, skip: set[int] = frozenset()) -> McapLogWriter:
    writer = McapLogWriter(path)
    for k in range(n):
        if k not in skip:
            writer.write(KEY, encode(state(k)), log_time_ns=10**9 + k * 2_500_000)
    return writer


def test_messages_are_json_with_a_jsonschema_and_read_back(tmp_path):
    path = tmp_path / "run.mcap"
    writer = write_states(path, 100)
    writer.write("vaeloco/anymal_b/operator/gait", encode(GaitParams(swing_s=0.3)), 2 * 10**9)
    writer.close()
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary.statistics.message_count == 101
        schemas = {s.name: s for s in summary.schemas.values()}
        assert schemas["vaeloco.RobotState"].encoding == "jsonschema"
        assert all(c.message_encoding == "json" for c in summary.channels.values())
        states = [json.loads(m.data) for _, c, m in reader.iter_messages(topics=[KEY])]
    assert [s["k"] for s in states] == list(range(100))
    assert states[50]["q"] == pytest.approx([0.5] * 12)


def test_invalid_payloads_are_kept_on_a_raw_channel(tmp_path):
    path = tmp_path / "run.mcap"
    writer = McapLogWriter(path)
    writer.write("vaeloco/anymal_b/operator/gait/set", b'{"swing_s": NaN}', 10**9)
    writer.close()
    (summary,) = summarize(path)
    assert summary.schema == RAW_SCHEMA and summary.count == 1


def test_info_counts_rates_and_sequence_gaps(tmp_path):
    path = tmp_path / "run.mcap"
    write_states(path, 400, skip={10, 11, 12, 200}).close()
    (summary,) = summarize(path)
    assert summary.count == 396
    assert summary.sequence_gaps == 4
    assert summary.rate_hz == pytest.approx(395 / (399 * 0.0025), rel=1e-6)  # intervals / span


def test_recover_keeps_everything_but_the_unfinished_chunk(tmp_path):
    path = tmp_path / "killed.mcap"
    writer = write_states(path, 4000)  # 10 s at 400 Hz
    writer.flush()  # what the recorder does periodically; then the process dies: no close()
    truncated = path.read_bytes()
    path.write_bytes(truncated)
    with pytest.raises(Exception):  # noqa: B017 (whatever the reader raises, it cannot index it)
        summarize(path)
    report = recover(path, tmp_path / "fixed.mcap")
    assert report.truncated
    (summary,) = summarize(tmp_path / "fixed.mcap")
    assert summary.count == report.messages
    assert 4000 - summary.count < 400  # lost less than the last second
    assert summary.sequence_gaps == 0


def test_states_load_back_as_episode_arrays(tmp_path):
    path = tmp_path / "run.mcap"
    write_states(path, 50).close()
    episode = load_states(path, KEY)
    assert episode.ticks == 50
    np.testing.assert_allclose(episode["q"][:, 0], 0.01 * np.arange(50))
    np.testing.assert_array_equal(episode["k"], np.arange(50))


def planner_latent(k: int, recipe: str) -> bytes:
    from vaeloco.shared.messages import PlannerLatent

    return encode(PlannerLatent(k=k, seq=k, drive=0.5, z=np.zeros(6), drive_dim=1, trot_dim=3,
                                recipe=recipe, z_encoded=np.full(6, 0.1)))


def test_the_planners_recipe_is_a_metadata_record(tmp_path):
    path = tmp_path / "run.mcap"
    writer = McapLogWriter(path)
    topic = "vaeloco/anymal_b/planner/latent"
    for k, recipe in ((1, "paper"), (2, "paper"), (3, "quadrature")):
        writer.write(topic, planner_latent(k, recipe), log_time_ns=k)
    writer.close()
    with open(path, "rb") as f:
        reader = make_reader(f)
        records = [m.metadata for m in reader.iter_metadata() if m.name == "vaeloco.planner"]
        latents = [json.loads(m.data) for _, _, m in reader.iter_messages(topics=[topic])]
    assert [(r["recipe"], r["from_k"]) for r in records] == [("paper", "1"), ("quadrature", "3")]
    assert records[0]["drive_dim"] == "1" and latents[0]["z_encoded"] == [0.1] * 6


def test_a_map_whose_schema_is_not_a_string_does_not_stop_the_recording(tmp_path):
    import msgpack

    path = tmp_path / "run.mcap"
    writer = McapLogWriter(path)
    writer.write("vaeloco/anymal_b/x/y", msgpack.packb({"schema": []}), 10**9)  # 9 bytes
    writer.write("vaeloco/anymal_b/operator/gait", encode(GaitParams()), 2 * 10**9)
    writer.close()
    counts = {s.topic: (s.schema, s.count) for s in summarize(path)}
    assert counts["vaeloco/anymal_b/x/y"] == (RAW_SCHEMA, 1)
    assert counts["vaeloco/anymal_b/operator/gait"] == ("vaeloco.GaitParams", 1)
