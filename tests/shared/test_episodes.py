import numpy as np
import pytest

from tests.helpers import valid_message
from vaeloco.shared.episodes import STATE_ARRAYS, Episode, EpisodeRecorder
from vaeloco.shared.messages import RobotState


def test_recorder_stacks_states_and_extras_and_files_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    states = [valid_message(RobotState, rng) for _ in range(25)]
    recorder = EpisodeRecorder()
    for i, state in enumerate(states):
        recorder.add(state, command_twist=np.array([0.1 * i, 0.0, 0.2]))
    episode = recorder.episode(robot="anymal_b", seed=3)
    path = tmp_path / "episode_00000.npz"
    episode.save(path)
    loaded = Episode.load(path)
    assert loaded.ticks == 25 and loaded.meta == {"robot": "anymal_b", "seed": 3}
    for name in STATE_ARRAYS:
        np.testing.assert_array_equal(loaded[name], np.stack([getattr(s, name) for s in states]))
    np.testing.assert_allclose(loaded["command_twist"][:, 0], 0.1 * np.arange(25))


def test_extras_must_cover_every_tick():
    rng = np.random.default_rng(1)
    recorder = EpisodeRecorder()
    recorder.add(valid_message(RobotState, rng), gait=np.zeros(3))
    recorder.add(valid_message(RobotState, rng))
    with pytest.raises(ValueError, match="gait"):
        recorder.episode()


def test_a_file_that_is_no_episode_is_refused(tmp_path):
    path = tmp_path / "x.npz"
    np.savez(path, q=np.zeros((3, 12)))
    with pytest.raises(ValueError, match="not an episode"):
        Episode.load(path)
