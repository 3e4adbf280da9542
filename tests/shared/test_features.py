"""State features: shapes, torque scaling, streaming == vectorised, re-anchoring.

``synthetic_trot_episode`` (a trot-like episode from sinusoids, no simulator) is shared with the
training and decoding tests.
"""

from __future__ import annotations

import numpy as np
import pytest

from vaeloco.shared.episodes import Episode, EpisodeRecorder
from vaeloco.shared.features import (
    FEATURE_NAMES,
    FEATURE_SLICES,
    STATE_DIM,
    STD_FLOOR,
    AnchorConfig,
    AnchorTracker,
    FeatureBuffer,
    FeatureStats,
    encoder_windows,
    episode_features,
    torque_limit_nm,
)
from vaeloco.shared.geometry import quat_from_roll_pitch_yaw, roll_pitch_yaw
from vaeloco.shared.messages import RobotState

RATE_HZ = 400.0
PAIR_A, PAIR_B = (0, 3), (1, 2)


def trot_schedule(ticks: int, swing_s: float, stance_s: float,
                  start_stance_s: float = 0.2) -> tuple[np.ndarray, np.ndarray]:
    """Planned contact (T, 4) and per-leg swing progress in [0, 1] (T, 4) of a trot."""
    contact = np.ones((ticks, 4))
    progress = np.zeros((ticks, 4))
    swing_n, stance_n = int(round(swing_s * RATE_HZ)), int(round(stance_s * RATE_HZ))
    k, pair = int(round(start_stance_s * RATE_HZ)), 0
    while k < ticks:
        legs = PAIR_A if pair == 0 else PAIR_B
        end = min(k + swing_n, ticks)
        for leg in legs:
            contact[k:end, leg] = 0.0
            progress[k:end, leg] = (np.arange(k, end) - k + 0.5) / swing_n
        k = end + stance_n
        pair = 1 - pair
    return contact, progress


def synthetic_trot_episode(seconds: float = 6.0, swing_s: float = 0.25, stance_s: float = 0.05,
                           vx: float = 0.3, wz: float = 0.2, seed: int = 0,
                           torque_limit: float = 40.0) -> Episode:
    """A trot-like episode with every Episode array (hand-made kinematics, not physics)."""
    rng = np.random.default_rng(seed)
    ticks = int(round(seconds * RATE_HZ))
    t = np.arange(ticks) / RATE_HZ
    contact, progress = trot_schedule(ticks, swing_s, stance_s)
    lift = np.sin(np.pi * progress) * (contact < 0.5)  # (T, 4) swing bump
    q_stand = np.array([0.0, 0.4, -0.8] * 2 + [0.0, -0.4, 0.8] * 2)
    q = np.tile(q_stand, (ticks, 1))
    for leg in range(4):
        sgn = 1.0 if leg < 2 else -1.0
        q[:, 3 * leg + 1] += sgn * 0.35 * lift[:, leg]
        q[:, 3 * leg + 2] -= sgn * 0.7 * lift[:, leg]
        q[:, 3 * leg] += 0.02 * np.sin(2 * np.pi * t / (2 * (swing_s + stance_s)))
    nominal_feet = np.array([[0.33, 0.2, -0.5], [0.33, -0.2, -0.5], [-0.33, 0.2, -0.5],
                             [-0.33, -0.2, -0.5]])
    feet = np.tile(nominal_feet, (ticks, 1, 1))
    feet[..., 2] += 0.1 * lift
    feet[..., 0] += 0.05 * (progress - 0.5) * (contact < 0.5)
    in_contact = contact.sum(axis=1, keepdims=True)
    force_z = 30.0 * 9.81 * contact / np.maximum(in_contact, 1.0)
    yaw = wz * t
    roll = 0.02 * np.sin(2 * np.pi * t / (2 * (swing_s + stance_s)))
    pitch = 0.01 * np.cos(2 * np.pi * t / (2 * (swing_s + stance_s)))
    quat = quat_from_roll_pitch_yaw(roll, pitch, yaw)
    force_world = np.zeros((ticks, 4, 3))
    force_world[..., 2] = force_z
    force_world[..., 0] = 5.0 * contact * np.cos(yaw)[:, None]
    force_world[..., 1] = 5.0 * contact * np.sin(yaw)[:, None]
    tau = np.zeros((ticks, 12))
    for leg in range(4):
        tau[:, 3 * leg + 1] = 0.03 * force_z[:, leg] * (1 if leg < 2 else -1)
        tau[:, 3 * leg + 2] = -0.05 * force_z[:, leg] * (1 if leg < 2 else -1)
    tau = np.clip(tau + rng.normal(0, 0.2, tau.shape), -torque_limit, torque_limit)
    twist = np.zeros((ticks, 6))
    twist[:, 0] = vx + 0.02 * np.sin(4 * np.pi * t / (2 * (swing_s + stance_s)))
    twist[:, 5] = wz
    pos = np.zeros((ticks, 3))
    pos[:, 0] = np.cumsum(vx * np.cos(yaw)) / RATE_HZ
    pos[:, 1] = np.cumsum(vx * np.sin(yaw)) / RATE_HZ
    pos[:, 2] = 0.5 + 0.005 * np.sin(2 * np.pi * t / (swing_s + stance_s))
    qd = np.gradient(q, axis=0) * RATE_HZ
    arrays = {
        "k": np.arange(ticks, dtype=np.int64), "t": t, "base_pos_world": pos,
        "base_quat_world": quat, "base_twist_base": twist, "q": q + rng.normal(0, 1e-3, q.shape),
        "qd": qd, "tau": tau, "foot_pos_base": feet.reshape(ticks, 12),
        "foot_force_world": force_world.reshape(ticks, 12), "contact": contact.copy(),
        "command_twist": np.tile([vx, 0.0, wz], (ticks, 1)), "planned_contact": contact.copy(),
        "gait": np.tile([swing_s, stance_s, 0.1], (ticks, 1)),
    }
    return Episode(arrays, {"robot": "anymal_b", "seed": seed, "fell": False})


def states_of(episode: Episode) -> list[RobotState]:
    a = episode.arrays
    return [RobotState(k=int(a["k"][i]), t=float(a["t"][i]), seq=i,
                       **{name: a[name][i] for name in ("base_pos_world", "base_quat_world",
                                                        "base_twist_base", "q", "qd", "tau",
                                                        "foot_pos_base", "foot_force_world",
                                                        "contact")})
            for i in range(episode.ticks)]


@pytest.fixture(scope="module")
def episode() -> Episode:
    return synthetic_trot_episode(seconds=3.0)


def test_shapes_names_and_blocks(episode: Episode) -> None:
    feats = episode_features(episode.arrays, 40.0)
    assert feats.shape == (episode.ticks, STATE_DIM) == (episode.ticks, len(FEATURE_NAMES))
    np.testing.assert_array_equal(feats[:, FEATURE_SLICES["q"]], episode["q"])
    np.testing.assert_array_equal(feats[:, FEATURE_SLICES["ee"]], episode["foot_pos_base"])
    np.testing.assert_array_equal(feats[:, FEATURE_SLICES["cdot"]], episode["base_twist_base"])
    windows = encoder_windows(feats, np.array([158, 200]))
    assert windows.shape == (2, 80, STATE_DIM)
    np.testing.assert_array_equal(windows[1, -1], feats[200])
    np.testing.assert_array_equal(windows[1, -2], feats[198])
    np.testing.assert_array_equal(windows[1, 0], feats[200 - 158])
    with pytest.raises(ValueError):
        encoder_windows(feats, np.array([157]))


def test_torques_scaled_by_the_robot_limit(episode: Episode) -> None:
    assert torque_limit_nm("anymal_b") == 40.0 and torque_limit_nm("anymal_c") == 80.0
    tau_b = episode_features(episode.arrays, torque_limit_nm("anymal_b"))[:, FEATURE_SLICES["tau"]]
    arrays_c = dict(episode.arrays, tau=2.0 * episode["tau"])  # twice the torque, twice the limit
    tau_c = episode_features(arrays_c, torque_limit_nm("anymal_c"))[:, FEATURE_SLICES["tau"]]
    np.testing.assert_allclose(tau_b, episode["tau"] / 40.0)
    np.testing.assert_allclose(tau_c, tau_b)


def test_contact_forces_in_the_heading_frame_zero_in_swing(episode: Episode) -> None:
    lam = episode_features(episode.arrays, 40.0)[:, FEATURE_SLICES["lambda"]].reshape(-1, 4, 3)
    contact = episode["contact"] > 0.5
    # synthetic forces are 5 N along the robot's heading and m g / n up, in contact only
    np.testing.assert_allclose(lam[..., 0][contact], 5.0, atol=1e-9)
    np.testing.assert_allclose(lam[..., 1][contact], 0.0, atol=1e-9)
    assert (lam[~contact] == 0.0).all()
    assert lam[..., 2][contact].min() > 50.0


def test_streaming_equals_vectorised_bit_for_bit(episode: Episode) -> None:
    feats = episode_features(episode.arrays, 40.0)
    buffer = FeatureBuffer(40.0)
    windows_stream, due_ticks = [], []
    for i, state in enumerate(states_of(episode)):
        row = buffer.push(state)
        np.testing.assert_array_equal(row, feats[i])
        if buffer.ready:
            windows_stream.append(buffer.window())
            if buffer.due:
                due_ticks.append(i)
    ks = np.arange(buffer.capacity - 1, episode.ticks)
    np.testing.assert_array_equal(np.stack(windows_stream), encoder_windows(feats, ks))
    assert buffer.capacity == 159
    assert due_ticks[:3] == [158, 160, 162]  # f_enc = 200 Hz samples


def test_recorder_roundtrip_gives_the_same_features(tmp_path, episode: Episode) -> None:
    recorder = EpisodeRecorder()
    for state in states_of(episode):
        recorder.add(state)
    path = tmp_path / "episode_0.npz"
    recorder.episode(robot="anymal_b").save(path)
    loaded = Episode.load(path)
    np.testing.assert_array_equal(episode_features(loaded.arrays, 40.0),
                                  episode_features(episode.arrays, 40.0))


def test_reanchoring_at_pair_a_touchdown(episode: Episode) -> None:
    feats = episode_features(episode.arrays, 40.0)
    dc = feats[:, FEATURE_SLICES["dc"]]
    contact = episode["contact"]
    both_a = (contact[:, 0] > 0.5) & (contact[:, 3] > 0.5)
    touchdowns = np.flatnonzero(both_a[1:] & ~both_a[:-1]) + 1
    assert len(touchdowns) >= 2
    anchors = [0, *touchdowns]
    for k in anchors:
        np.testing.assert_allclose(dc[k, :3], 0.0, atol=1e-12)  # position in the new anchor
        np.testing.assert_allclose(dc[k, 5], 0.0, atol=1e-12)  # relative yaw
    # between anchors: position and yaw grow from the anchor, in the anchor's heading frame
    k0, k1 = anchors[1], anchors[2]
    mid = (k0 + k1) // 2
    vx, wz = episode["command_twist"][0, 0], episode["command_twist"][0, 2]
    assert dc[mid, 0] == pytest.approx(vx * (mid - k0) / RATE_HZ, rel=0.05)
    assert abs(dc[mid, 1]) < 0.2 * dc[mid, 0]
    assert dc[mid, 5] == pytest.approx(wz * (mid - k0) / RATE_HZ, rel=1e-6)
    rpy = roll_pitch_yaw(episode["base_quat_world"])
    np.testing.assert_allclose(dc[:, 3:5], rpy[:, :2])


def test_anchor_debounce_and_max_interval() -> None:
    tracker = AnchorTracker(AnchorConfig(min_interval_ticks=5, max_interval_ticks=20))
    up, down = np.ones(4), np.array([0.0, 1.0, 1.0, 0.0])
    events = [tracker.update(c) for c in [up, down, up, down, up] + [down] * 4 + [up] * 30]
    # tick 0 anchors; touchdowns at 2 and 4 are within 5 ticks -> ignored; touchdown at 9 anchors;
    # then nothing until the max interval (20 ticks later, at 29)
    assert [i for i, e in enumerate(events) if e] == [0, 9, 29]


def test_feature_stats_roundtrip_and_floor(episode: Episode) -> None:
    feats = episode_features(episode.arrays, 40.0)
    stats = FeatureStats.from_rows(feats)
    z = stats.standardise(feats)
    above_floor = feats.std(axis=0) > STD_FLOOR
    np.testing.assert_allclose(z.mean(axis=0), 0.0, atol=1e-9)
    np.testing.assert_allclose(z.std(axis=0)[above_floor], 1.0, rtol=1e-9)
    # a feature that varies less than its floor is scaled by the floor: its spread stays < 1
    assert (z.std(axis=0)[~above_floor] < 1.0).all()
    assert (stats.std >= STD_FLOOR).all()
    np.testing.assert_allclose(stats.unstandardise(z), feats, atol=1e-12)


def test_feature_stats_without_floors_standardise_every_feature_to_unit_spread(
        episode: Episode) -> None:
    feats = episode_features(episode.arrays, 40.0)
    stats = FeatureStats.from_rows(feats, std_floors=False)
    z = stats.standardise(feats)
    varying = feats.std(axis=0) > 1e-9  # (a constant feature stays constant)
    assert (feats.std(axis=0) < STD_FLOOR).any(), "no feature varies less than its floor"
    np.testing.assert_allclose(z.std(axis=0)[varying], 1.0, rtol=1e-9)
