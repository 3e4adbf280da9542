"""Training: a tiny model on synthetic periodic data learns; resume continues; metrics logged."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from tests.shared.test_features import synthetic_trot_episode
from vaeloco.shared.vae import VaeConfig
from vaeloco.shared.vae_model import load_model
from vaeloco.train import TrainConfig, load_state, refresh_latent, split_names, train
from vaeloco.training_curve import plot_curves

TINY_NET = VaeConfig(latent=4, width=32, n_states=8, stride=2)


def tiny(**fields) -> TrainConfig:
    """A few hundred steps of a tiny network on the synthetic data."""
    return TrainConfig(model=TINY_NET, batch=64, **fields)


def synthetic_dataset(folder: Path, episodes: int = 4, seconds: float = 5.0) -> Path:
    """A folder of synthetic trot episodes with different commands (episode_<i>.npz)."""
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    for i in range(episodes):
        vx, wz = rng.uniform(-0.4, 0.4), rng.uniform(-0.3, 0.3)
        synthetic_trot_episode(seconds=seconds, vx=vx, wz=wz, seed=i).save(
            folder / f"episode_{i}.npz")
    (folder / "dataset.json").write_text(json.dumps({"episodes": episodes, "synthetic": True}))
    return folder


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    return synthetic_dataset(tmp_path_factory.mktemp("data"))


def read_metrics(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]


def test_split_every_tenth_episode_held_out() -> None:
    names = [f"episode_{i}" for i in range(25)]
    train_names, val = split_names(names)
    assert val == ["episode_9", "episode_19"] and len(train_names) == 23
    assert split_names(["a", "b", "c"]) == (["a", "b"], ["c"])


def test_tiny_model_learns_and_writes_metrics_card_checkpoint(dataset: Path, tmp_path) -> None:
    out = tmp_path / "tiny"
    path = train(dataset, out, tiny(steps=400, eval_every=100, checkpoint_every=200, seed=0),
                 work_dir=tmp_path / "work", progress=False)
    metrics = read_metrics(out)
    assert [m["step"] for m in metrics] == [100, 200, 300, 400]
    for key in ("train_total", "train_mse", "train_kl", "train_bce", "val_mse", "val_kl",
                "val_bce", "val_contact_accuracy", "val_mse_per_element", "wall_s"):
        assert all(np.isfinite(m[key]) for m in metrics), key
    assert metrics[-1]["train_total"] < 0.5 * metrics[0]["train_total"]
    assert metrics[-1]["val_mse"] < metrics[0]["val_mse"]
    assert metrics[-1]["val_contact_accuracy"] > 0.8
    card = json.loads((out / "card.json").read_text())
    assert card["steps"] == 400 and card["data"]["val_episodes"] == 1
    assert (out / "card.md").read_text().startswith("# tiny")
    model = load_model(path)
    assert model.config.latent == 4 and model.latent is not None
    assert 0 <= model.latent.drive_dim < 4
    assert model.nominal_window.shape == (8, 60)
    info = refresh_latent(path, dataset)  # rediscovery rewrites the same dims into the file
    assert info is not None and info.drive_dim == model.latent.drive_dim
    assert "latent_refreshed" in load_model(path).card


def test_resume_continues_step_count_and_rng(dataset: Path, tmp_path) -> None:
    def steps(n: int) -> TrainConfig:
        return tiny(steps=n, eval_every=50, checkpoint_every=50, seed=3)

    straight = train(dataset, tmp_path / "a", steps(100), work_dir=tmp_path / "wa",
                     progress=False)
    train(dataset, tmp_path / "b", steps(50), work_dir=tmp_path / "wb", progress=False)
    resumed = train(dataset, tmp_path / "b", steps(100), work_dir=tmp_path / "wb",
                    progress=False)
    assert [m["step"] for m in read_metrics(tmp_path / "b")] == [50, 100]
    state = load_state(tmp_path / "wb" / "state.pt.xz")
    assert state["step"] == 100
    a, b = load_model(straight).net.state_dict(), load_model(resumed).net.state_dict()
    for key in a:  # same sample order, noise and optimiser state as an uninterrupted run
        torch.testing.assert_close(a[key], b[key], rtol=0, atol=0)
    # no resume: starts again from step 0
    train(dataset, tmp_path / "b", steps(50), work_dir=tmp_path / "wb", resume=False,
          progress=False)
    assert [m["step"] for m in read_metrics(tmp_path / "b")] == [50]


def test_state_lives_with_the_run_and_milestones_are_kept(dataset: Path, tmp_path) -> None:
    out = tmp_path / "run"
    train(dataset, out, tiny(steps=150, eval_every=50, checkpoint_every=100, milestones=(50,),
                             seed=1), progress=False)
    state = load_state(out / "state.pt.xz")  # beside the model by default
    assert state["step"] == 150 and state["contact_target"] == "measured"
    kept = out / "milestones" / "step_0000050"
    assert json.loads((kept / "card.json").read_text())["steps"] == 50
    assert load_model(kept / "model.pt").config.latent == 4
    final = load_model(out / "model.pt").net.state_dict()
    early = load_model(kept / "model.pt").net.state_dict()
    assert any(not torch.equal(final[k], early[k]) for k in final)  # a copy of step 50, not 150
    png = plot_curves([out], tmp_path / "curve.png")
    assert png.stat().st_size > 10_000 and [m["step"] for m in read_metrics(out)] == [50, 100, 150]


def test_force_noise_changes_only_the_encoders_input_and_a_resume_keeps_it(dataset: Path,
                                                                            tmp_path) -> None:
    """Noise on the encoder's foot forces: the trained weights differ from a noise-free run of
    the same seed, the held-out evaluation (no noise) is still finite, and a resumed run keeps
    the noise it started with (recorded in the state and the card)."""
    def config(n: int, noise: float) -> TrainConfig:
        return tiny(steps=n, eval_every=50, checkpoint_every=50, seed=3, force_noise_std=noise)

    plain = train(dataset, tmp_path / "a", config(50, 0.0), progress=False)
    noisy = train(dataset, tmp_path / "b", config(50, 1.0), progress=False)
    a, b = load_model(plain).net.state_dict(), load_model(noisy).net.state_dict()
    assert any(not torch.equal(a[key], b[key]) for key in a)
    resumed = train(dataset, tmp_path / "b", config(100, 0.0), progress=False)
    card = load_model(resumed).card
    assert card["data"]["force_noise_std"] == 1.0  # the run's own, not the resume's 0
    assert load_state(tmp_path / "b" / "state.pt.xz")["force_noise_std"] == 1.0
    assert math.isfinite(card["val"]["val_total"])
    with pytest.raises(ValueError, match="force_noise_std"):
        train(dataset, tmp_path / "c", config(50, -1.0), progress=False)
