"""MCAP files: protobuf channels with their descriptors, nothing lost, repairable when killed."""

import time

import msgpack
import numpy as np
import pytest
from mcap.reader import make_reader

from vaeloco import log
from vaeloco.services.recorder.log_tools import recover, summarize
from vaeloco.services.recorder.mcap_log import McapLogWriter
from vaeloco.shared.log_schema import RAW_SCHEMA
from vaeloco.shared.log_stream import LogStreamConfig
from vaeloco.shared.messages import GaitParams, Plan, PlannerLatent, RobotState, encode

ROBOT = "anymal_b"
KEY = "vaeloco/anymal_b/sim/state"
NO_SCENE = LogStreamConfig(with_scene=False)


def state(k: int) -> RobotState:
    z = np.zeros
    return RobotState(k=k, t=k / 400, seq=k, base_pos_world=np.array([0.0, 0.0, 0.5]),
                      base_quat_world=np.array([1.0, 0, 0, 0]), base_twist_base=z(6),
                      q=np.full(12, 0.01 * k), qd=z(12), tau=z(12), foot_pos_base=z(12),
                      foot_force_world=z(12), contact=np.ones(4))


def plan(k: int, horizon: int = 20) -> Plan:
    rows = np.arange(horizon, dtype=float)[:, None]
    return Plan(k=k, seq=k, source="vae", swing_reference="joints",
                base_pos_world=np.hstack([rows, rows, rows]),
                base_quat_world=np.tile([1.0, 0, 0, 0], (horizon, 1)),
                base_twist_base=np.zeros((horizon, 6)), q=np.tile(rows, 12),
                qd=np.zeros((horizon, 12)), foot_pos_world=np.tile(rows, 12),
                foot_vel_world=np.zeros((horizon, 12)), contact=np.ones((horizon, 4)),
                gait=GaitParams(swing_s=0.3))


def write_states(path, n: int, skip: set[int] = frozenset(), config=NO_SCENE) -> McapLogWriter:
    writer = McapLogWriter(path, ROBOT, config=config)
    for k in range(n):
        if k not in skip:
            writer.write(KEY, encode(state(k)), log_time_ns=10**9 + k * 2_500_000,
                         publish_time_ns=10**9 + k * 2_500_000 - 1000)
    return writer


def test_messages_are_protobuf_with_their_descriptors_and_read_back(tmp_path):
    path = tmp_path / "run.mcap"
    writer = write_states(path, 100)
    writer.write("vaeloco/anymal_b/operator/gait", encode(GaitParams(swing_s=0.3)), 2 * 10**9)
    writer.close()
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary.statistics.message_count == 101
        schemas = {s.name: s for s in summary.schemas.values()}
        assert schemas["vaeloco.RobotState"].encoding == "protobuf"
        assert all(c.message_encoding == "protobuf" for c in summary.channels.values())
        publish = [m.publish_time for _, _, m in reader.iter_messages(topics=[KEY])]
    run = log.load(path)
    states = run["sim/state"]
    assert states["k"].tolist() == list(range(100))
    np.testing.assert_allclose(states["q"][50], 0.5, rtol=4e-5)  # 15 mantissa bits in the log
    np.testing.assert_allclose(states.t_s, np.arange(100) / 400, atol=1e-9)  # exact time
    assert publish[0] == 10**9 - 1000  # the sender's time, not the receive time
    assert run["operator/gait"]["swing_s"].tolist() == [0.3]


def test_invalid_payloads_are_kept_on_a_raw_channel(tmp_path):
    path = tmp_path / "run.mcap"
    writer = McapLogWriter(path, ROBOT, config=NO_SCENE)
    writer.write("vaeloco/anymal_b/operator/gait", b"\x93garbage", 10**9)
    writer.close()
    (summary,) = summarize(path)
    assert summary.schema == RAW_SCHEMA and summary.count == 1
    raw = log.load(path)["operator/gait"]
    assert raw["payload"][0] == b"\x93garbage" and "msgpack" in raw["error"][0]


def test_gait_requests_are_decoded_from_json_and_msgpack(tmp_path):
    path = tmp_path / "run.mcap"
    writer = McapLogWriter(path, ROBOT, config=NO_SCENE)
    topic = "vaeloco/anymal_b/operator/gait/set"
    writer.write(topic, b'{"swing_s": 0.25, "vx": 0.3}', 10**9)
    writer.write(topic, msgpack.packb({"amplitude": 1.5}), 2 * 10**9)
    writer.write(topic, b'{"swing_s": NaN}', 3 * 10**9)
    writer.close()
    run = log.load(path)
    requests = run.channels[topic]
    assert requests.schema == "vaeloco.GaitRequest" and len(requests) == 2
    np.testing.assert_array_equal(requests["swing_s"], [0.25, np.nan])  # absent stays absent
    np.testing.assert_array_equal(requests["amplitude"], [np.nan, 1.5])
    rejected = run.channels[f"{topic}#{RAW_SCHEMA}"]
    assert "NaN" in rejected["error"][0]


def test_a_plan_is_logged_every_tick_and_its_horizon_at_10_hz(tmp_path):
    path = tmp_path / "run.mcap"
    writer = McapLogWriter(path, ROBOT, config=NO_SCENE)
    for k in range(100):
        writer.write("vaeloco/anymal_b/planner/plan", encode(plan(k)), 10**9 + k)
    writer.close()
    run = log.load(path)
    ticks = run["planner/plan"]
    assert ticks.schema == "vaeloco.PlanTick" and ticks["k"].tolist() == list(range(100))
    assert ticks["contact"].shape == (100, 4) and "q" not in ticks.fields
    assert ticks["gait.swing_s"][0] == pytest.approx(0.3)
    horizon = run["planner/plan/horizon"]
    assert horizon["k"].tolist() == [0, 40, 80]
    assert horizon.sequence.tolist() == [0, 1, 2]  # decimated, not gaps: `log info` says none
    assert horizon["horizon_rows"].tolist() == [20] * 3
    np.testing.assert_allclose(horizon["base_pos_world"][0].reshape(20, 3)[:, 0], np.arange(20))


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
    episode = log.load(path).states()
    assert episode.ticks == 50
    np.testing.assert_allclose(episode["q"][:, 0], 0.01 * np.arange(50), rtol=4e-5)
    np.testing.assert_array_equal(episode["k"], np.arange(50))


def planner_latent(k: int, recipe: str, deviations: str = "") -> bytes:
    return encode(PlannerLatent(k=k, seq=k, drive=0.5, z=np.zeros(6), drive_dim=1, trot_dim=3,
                                recipe=recipe, z_encoded=np.full(6, 0.1),
                                action=np.array([0.3, 0.0, 0.1]), drive_swing_s=0.25,
                                deviations=deviations))


def test_the_planners_recipe_and_deviations_are_a_metadata_record(tmp_path):
    path = tmp_path / "run.mcap"
    writer = McapLogWriter(path, ROBOT, config=NO_SCENE)
    topic = "vaeloco/anymal_b/planner/latent"
    for k, recipe, deviations in ((1, "paper", ""), (2, "paper", ""),
                                  (3, "paper", "cadence map + twist feedback 1/s"),
                                  (4, "quadrature", "")):
        writer.write(topic, planner_latent(k, recipe, deviations), log_time_ns=k)
    writer.close()
    run = log.load(path)
    records = run.metadata["vaeloco.planner"]
    assert [(r["recipe"], r["deviations"], r["from_k"]) for r in records] == [
        ("paper", "", "1"), ("paper", "cadence map + twist feedback 1/s", "3"),
        ("quadrature", "", "4")]
    assert records[0]["drive_dim"] == "1"
    np.testing.assert_allclose(run["planner/latent"]["z_encoded"][0], 0.1, rtol=4e-5)
    np.testing.assert_allclose(run["planner/latent"]["action"][0], [0.3, 0.0, 0.1], rtol=4e-5)


def test_a_map_whose_schema_is_not_a_string_does_not_stop_the_recording(tmp_path):
    path = tmp_path / "run.mcap"
    writer = McapLogWriter(path, ROBOT, config=NO_SCENE)
    writer.write("vaeloco/anymal_b/x/y", msgpack.packb({"schema": []}), 10**9)  # 9 bytes
    writer.write("vaeloco/anymal_b/operator/gait", encode(GaitParams()), 2 * 10**9)
    writer.close()
    counts = {s.topic: (s.schema, s.count) for s in summarize(path)}
    assert counts["vaeloco/anymal_b/x/y"] == (RAW_SCHEMA, 1)
    assert counts["vaeloco/anymal_b/operator/gait"] == ("vaeloco.GaitParams", 1)


def test_states_bring_the_robot_in_3d(tmp_path):
    path = tmp_path / "run.mcap"
    write_states(path, 400, config=LogStreamConfig()).close()
    run = log.load(path)
    urdf = run.channels["/robot_description"]["data"][0]
    assert urdf.lstrip().startswith("<?xml") and "LF_KFE" in urdf
    tf = run.channels["/tf"]
    assert len(tf) == 50  # 50 Hz of 1 s
    first = {t["child_frame_id"]: t for t in tf["transforms"][0]}
    assert first["base"]["parent_frame_id"] == "world"
    assert first["base"]["translation"]["z"] == pytest.approx(0.5)
    assert {"LF_HIP", "LF_THIGH", "LF_SHANK", "LF_FOOT"} <= set(first)  # fixed ones too, once
    later = {t["child_frame_id"] for t in tf["transforms"][1]}
    assert "LF_SHANK" in later and "LF_FOOT" not in later  # moving joints only
    scene = run.channels["/scene"]
    assert len(scene) == 25
    feet = scene["entities"][0][0]
    assert feet["id"] == "feet" and len(feet["spheres"]) == 4


def test_measured_swings_and_full_supports_are_logged_as_they_end(tmp_path):
    path = tmp_path / "run.mcap"
    writer = McapLogWriter(path, ROBOT, config=NO_SCENE)
    # LF and RH swing from tick 40 to 160 (0.3 s), all four feet down again until tick 200.
    for k in range(240):
        contact = np.ones(4)
        if 40 <= k < 160:
            contact[[0, 3]] = 0.0
        if 200 <= k < 202:
            contact[1] = 0.0  # a 5 ms flicker: no step
        fields = {n: getattr(state(k), n) for n in RobotState.field_specs()}
        writer.write(KEY, encode(RobotState(**{**fields, "contact": contact})),
                     log_time_ns=10**9 + k)
    writer.close()
    phases = log.load(path).channels["/gait/phases"]
    rows = list(zip(phases["kind"], phases["leg"], phases["duration_s"], strict=True))
    # The first full support began before the log did: not measured.
    assert [r[:2] for r in rows] == [("swing", "LF"), ("swing", "RH"), ("full_support", "")]
    assert rows[0][2] == pytest.approx(0.3) and rows[2][2] == pytest.approx(0.1)
    assert phases.t_s[0] == pytest.approx(0.4)  # stamped when the phase ended


def test_a_killed_recorders_spool_recovers_into_the_log_form(tmp_path):
    from vaeloco.services.recorder.spool import WireSpool, spool_path

    log_path = tmp_path / "killed.mcap"
    spool = WireSpool(spool_path(log_path))
    for k in range(2000):  # 5 s of states, flushed, then the process dies: no close()
        spool.write(KEY, encode(state(k)), 10**9 + k * 2_500_000)
    spool.write("vaeloco/anymal_b/operator/gait/set", b'{"vx": 0.2}', 10**10)
    spool.flush()
    for k in range(2000, 2100):  # never flushed: lost with the process
        spool.write(KEY, encode(state(k)), 10**9 + k * 2_500_000)
    report = recover(log_path, tmp_path / "fixed.mcap")  # finds the spool beside the log
    assert report.truncated and "spool" in report.reason
    run = log.load(tmp_path / "fixed.mcap")
    assert run["sim/state"]["k"].tolist() == list(range(2000))  # everything flushed, in order
    assert run["operator/gait/set"]["vx"].tolist() == [0.2]
    assert run["sim/state"].schema == "vaeloco.RobotState"  # in the log form


def _write_spool_in_a_thread(path, n: int, finish: bool):
    import threading

    from vaeloco.services.recorder.spool import WireSpool

    spool = WireSpool(path)

    def write() -> None:
        for k in range(n):
            spool.write(KEY, encode(state(k)), 10**9 + k * 2_500_000)
            if k % 100 == 99:
                spool.flush()
                time.sleep(0.01)
        if finish:
            spool.close()

    thread = threading.Thread(target=write)
    thread.start()
    return thread


def test_a_spool_is_followed_while_it_is_written_until_its_end(tmp_path):
    from vaeloco.services.recorder.spool import follow

    path = tmp_path / "run.wire.mcap"
    writer = _write_spool_in_a_thread(path, 1000, finish=True)
    items = list(follow(path, writer_alive=lambda: True, poll_s=0.005))  # ends at the footer
    writer.join()
    assert [msgpack.unpackb(payload)["k"] for _, payload, *_ in items] == list(range(1000))


def test_following_a_spool_ends_with_its_last_chunk_when_the_writer_dies(tmp_path):
    from vaeloco.services.recorder.spool import follow

    path = tmp_path / "run.wire.mcap"
    writer = _write_spool_in_a_thread(path, 1050, finish=False)  # the last 50 never flushed
    items = list(follow(path, writer_alive=writer.is_alive, poll_s=0.005))
    assert [msgpack.unpackb(payload)["k"] for _, payload, *_ in items] == list(range(1000))


def test_anymal_c_comes_in_3d_too(tmp_path):
    """ANYmal C's URDF names some joints like links: every link still hangs from the world."""
    path = tmp_path / "run_c.mcap"
    writer = McapLogWriter(path, "anymal_c")
    for k in range(8):
        writer.write("vaeloco/anymal_c/sim/state", encode(state(k)), 10**9 + k * 2_500_000)
    writer.close()
    frames = log.load(path).channels["/tf"]["transforms"][0]
    parent = {t["child_frame_id"]: t["parent_frame_id"] for t in frames}
    assert parent["base"] == "world" and len(parent) > 13
    for link in parent:
        seen = set()
        while link != "world":
            assert link not in seen, f"a cycle through {link}"
            seen.add(link)
            link = parent[link]
