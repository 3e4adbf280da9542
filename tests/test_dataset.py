"""The expert dataset generator: files, card, determinism (in process and with a worker pool),
dropped episodes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from vaeloco.closed_loop import ClosedLoop
from vaeloco.dataset import COMMAND_RANGES, dataset_info, episode_seed, generate_dataset
from vaeloco.shared.episodes import STATE_ARRAYS, Episode

EXACT = ("k", "t", "command_twist", "planned_contact", "gait", "contact")


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    """0.2 min (two 6 s episodes) with seed 5: once in this process, once with 2 workers."""
    first = tmp_path_factory.mktemp("first")
    second = tmp_path_factory.mktemp("second")
    card_1 = generate_dataset("anymal_b", 0.2, 1, 5, first, episode_s=6.0, resample_s=2.0,
                              progress=False)
    card_2 = generate_dataset("anymal_b", 0.2, 2, 5, second, episode_s=6.0, resample_s=2.0,
                              progress=False)
    return first, card_1, second, card_2


def test_same_seed_gives_identical_episodes(two_runs):
    first, _, second, _ = two_runs
    files = sorted(p.name for p in first.glob("episode_*.npz"))
    assert files == ["episode_0000.npz", "episode_0001.npz"]
    assert files == sorted(p.name for p in second.glob("episode_*.npz"))
    for name in files:
        a, b = Episode.load(first / name), Episode.load(second / name)
        assert set(a.arrays) == set(b.arrays)
        for key in EXACT:
            assert np.array_equal(a[key], b[key]), key
        # Floating point too, to the bit: proxsuite's portable build (shared/proxqp.py) solves
        # the same way wherever the heap put its workspace.
        for key in set(a.arrays) - set(EXACT):
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    # Different episodes are different (seeded from (seed, index)).
    e0, e1 = Episode.load(first / files[0]), Episode.load(first / files[1])
    assert not np.array_equal(e0["command_twist"], e1["command_twist"])


def test_episode_contents(two_runs):
    first, card, _, _ = two_runs
    ep = Episode.load(first / "episode_0000.npz")
    assert ep.ticks == 2400
    assert all(name in ep.arrays for name in STATE_ARRAYS)
    assert ep["q"].shape == (2400, 12) and ep["t"].shape == (2400,)
    assert ep["command_twist"].shape == (2400, 3)
    assert ep["planned_contact"].shape == (2400, 4)
    assert np.allclose(ep["gait"], [0.5, 0.075, 0.10])
    assert np.array_equal(ep["k"], np.arange(2400))
    # Commands resampled every 2 s, uniformly inside the ranges.
    changes = np.flatnonzero(np.any(np.diff(ep["command_twist"], axis=0) != 0, axis=1)) + 1
    assert changes.tolist() == [800, 1600]
    for column, (low, high) in enumerate(COMMAND_RANGES.values()):
        assert low <= ep["command_twist"][:, column].min()
        assert ep["command_twist"][:, column].max() <= high
    # The robot trotted: planned and measured contact agree most of the time.
    agree = (ep["planned_contact"] == ep["contact"]).mean()
    assert agree > 0.95
    assert ep.meta["robot"] == "anymal_b" and ep.meta["seed"] == episode_seed(5, 0)
    assert ep.meta["fell"] is False


def test_card(two_runs):
    first, card, _, card_2 = two_runs
    on_disk = json.loads((first / "dataset.json").read_text())
    assert on_disk["counts"] == card["counts"]
    assert card["parameters"]["seed"] == 5 and card["parameters"]["robot"] == "anymal_b"
    assert card["parameters"]["gait"] == {"swing_s": 0.5, "stance_s": 0.075,
                                          "step_height_m": 0.1, "swings_s": [0.5],
                                          "stances_s": [0.075]}
    assert card["counts"]["episodes_kept"] == 2 and card["counts"]["episodes_dropped"] == 0
    assert card["counts"]["minutes_kept"] == pytest.approx(0.2)
    assert [e["seed"] for e in card["episodes"]] == [episode_seed(5, 0), episode_seed(5, 1)]
    assert card["dropped"] == []
    for episode in card["episodes"]:
        assert abs(episode["swing_median_s"] - 0.5) < 0.01
        assert episode["sim_s_per_wall_s"] > 0
    distances = card["zmp_support_line_distance_m"]
    for source in ("executed_centroidal", "executed_com_only", "executed_cop",
                   "planned_centroidal"):
        stats = distances[source]
        assert stats["n"] > 1000
        assert stats["p5"] <= stats["p50"] <= stats["p95"]
    assert card["speed"]["sim_s_per_wall_s_per_worker"] > 0
    # Same data, whatever the number of workers.
    assert card_2["counts"] == card["counts"]
    for key, value in distances["planned_centroidal"].items():
        assert card_2["zmp_support_line_distance_m"]["planned_centroidal"][key] == \
            pytest.approx(value, abs=1e-6)
    text = dataset_info(first)
    assert "2 kept of 2" in text and "swing 0.5 s, full stance 0.075 s" in text and "ZMP" in text


def test_a_fallen_episode_is_dropped_and_listed(tmp_path, monkeypatch):
    calls = {"n": 0}

    def falls_after_a_second(self):
        calls["n"] += 1
        return "base height 0.1 m < 0.3 m (test)" if calls["n"] >= 400 else None

    monkeypatch.setattr(ClosedLoop, "fall_reason", falls_after_a_second)
    card = generate_dataset("anymal_b", 0.05, 1, 1, tmp_path, episode_s=3.0, progress=False)
    assert list(tmp_path.glob("episode_*.npz")) == []
    assert card["counts"]["episodes_kept"] == 0 and card["counts"]["episodes_dropped"] == 1
    dropped = card["dropped"][0]
    assert dropped["index"] == 0 and dropped["fell_at_s"] == pytest.approx(1.0)
    assert "test" in dropped["reason"]
    assert "dropped #0" in dataset_info(tmp_path / "dataset.json")


def test_an_interrupted_generation_resumes_from_the_finished_episodes(two_runs, tmp_path,
                                                                       monkeypatch):
    """Kill after episode 0 (its summary is left), run again: only episode 1 is simulated, and
    the card is the same as an uninterrupted run's."""
    import vaeloco.dataset as dataset

    first, card_1, _, _ = two_runs
    for name in ("episode_0000.npz", "summary_0000.npz"):
        (tmp_path / name).write_bytes((first / name).read_bytes())
    simulated = []
    real_run_episode = dataset.run_episode

    def counting(job, progress=None):
        simulated.append(job.index)
        return real_run_episode(job, progress)

    monkeypatch.setattr(dataset, "run_episode", counting)
    card = generate_dataset("anymal_b", 0.2, 1, 5, tmp_path, episode_s=6.0, resample_s=2.0,
                            progress=False)
    assert simulated == [1]
    assert card["speed"]["episodes_resumed"] == 1
    assert card["counts"] == card_1["counts"]
    assert ([e["seed"] for e in card["episodes"]] == [e["seed"] for e in card_1["episodes"]])
    for name in ("executed_centroidal", "planned_centroidal"):
        assert card["zmp_support_line_distance_m"][name]["n"] == \
            card_1["zmp_support_line_distance_m"][name]["n"]
    # Another seed into the same folder simulates everything again (no stale summaries taken).
    simulated.clear()
    generate_dataset("anymal_b", 0.1, 1, 6, tmp_path, episode_s=6.0, resample_s=2.0,
                     progress=False)
    assert simulated == [0]


def test_several_cadences_one_per_episode_in_turn(tmp_path):
    """--swings 0.5,0.25 --stances 0.1,0.025: episode 0 trots at 0.5 s with 0.1 s of full
    support, episode 1 at 0.25 s with 0.025 s, as measured from the robot's own contacts; the
    gait row and the card say so; resuming into that folder with another gait list keeps only
    the episodes whose gait it did not change."""
    card = generate_dataset("anymal_b", 0.2, 1, 3, tmp_path, episode_s=6.0, resample_s=3.0,
                            progress=False, swings_s=(0.5, 0.25), stances_s=(0.1, 0.025))
    assert card["parameters"]["gait"]["swings_s"] == [0.5, 0.25]
    assert card["parameters"]["gait"]["stances_s"] == [0.1, 0.025]
    measured = [e["swing_median_s"] for e in card["episodes"]]
    assert measured[0] == pytest.approx(0.5, rel=0.1)
    assert measured[1] == pytest.approx(0.25, rel=0.1)
    full_support = [e["full_stance_median_s"] for e in card["episodes"]]
    assert full_support[0] == pytest.approx(0.1, abs=0.025)
    assert full_support[1] == pytest.approx(0.025, abs=0.025)
    for index, gait in ((0, (0.5, 0.1)), (1, (0.25, 0.025))):
        episode = Episode.load(tmp_path / f"episode_{index:04d}.npz")
        assert np.all(episode["gait"][:, :2] == gait)
    again = generate_dataset("anymal_b", 0.2, 1, 3, tmp_path, episode_s=6.0, resample_s=3.0,
                             progress=False, swings_s=(0.25,), stances_s=(0.025,))
    assert again["speed"]["episodes_resumed"] == 1  # episode 1 was at 0.25 s / 0.025 s already
    assert again["episodes"][0]["swing_median_s"] == pytest.approx(0.25, rel=0.1)
    other_stance = generate_dataset("anymal_b", 0.1, 1, 3, tmp_path, episode_s=6.0,
                                    resample_s=3.0, progress=False, swings_s=(0.25,),
                                    stances_s=(0.05,))
    assert other_stance["speed"]["episodes_resumed"] == 0  # same swing, another full support


def test_swings_outside_the_gait_contract_are_refused(tmp_path):
    for swings_s in ((0.5, 0.9), (0.05,), ()):
        with pytest.raises(ValueError, match="swing"):
            generate_dataset("anymal_b", 0.1, 1, 0, tmp_path, swings_s=swings_s, progress=False)
    assert not list(tmp_path.glob("episode_*"))


def test_full_supports_that_do_not_fit_the_swings_are_refused(tmp_path):
    for stances_s in ((0.075, 0.05, 0.02), (0.5,), (-0.01,), ()):
        with pytest.raises(ValueError, match="full support"):
            generate_dataset("anymal_b", 0.1, 1, 0, tmp_path, swings_s=(0.5, 0.25),
                             stances_s=stances_s, progress=False)
    assert not list(tmp_path.glob("episode_*"))
