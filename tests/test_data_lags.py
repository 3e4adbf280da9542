"""`vaeloco model lags`: the encoder's trot-to-drive lag on fresh expert data (not the episode
discovery used) is the one the checkpoint's card holds for the dataset's cadence."""

import json
import math

import pytest
from click.testing import CliRunner

from vaeloco.cli import main
from vaeloco.dataset import generate_dataset
from vaeloco.evaluate import dataset_trot_lag_deg
from vaeloco.shared.model_paths import DEFAULT_MODEL
from vaeloco.shared.vae_model import load_model


@pytest.fixture(scope="module")
def fresh_data(tmp_path_factory):
    out = tmp_path_factory.mktemp("data")
    generate_dataset("anymal_b", minutes=0.2, workers=1, seed=11, out=out, episode_s=12.0,
                     progress=False)
    return out


def test_the_shipped_models_lag_on_fresh_expert_data_is_its_cards(fresh_data, tmp_path):
    result = CliRunner().invoke(main, ["model", "lags", str(DEFAULT_MODEL), "--data",
                                       str(fresh_data), "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    lags = json.loads((tmp_path / "data_lags.json").read_text())
    (cadence,) = lags["cadences"]  # the dataset's one swing, 0.5 s
    assert cadence["swing_s"] == pytest.approx(0.5)
    (episode,) = cadence["episodes"]
    assert episode["gait_frequency_hz"] == pytest.approx(1 / (2 * 0.575), rel=0.05)
    card_lag = dataset_trot_lag_deg(load_model(DEFAULT_MODEL).latent)
    assert abs(math.remainder(cadence["trot_to_drive_deg"] - card_lag, 360.0)) < 15.0, (
        cadence, card_lag)
    assert episode["trot_amplitude"] > 0.3 and episode["drive_amplitude"] > 0.3
    assert "| 0.5 |" in (tmp_path / "data_lags.md").read_text()


def test_a_folder_without_episodes_is_a_clear_error(tmp_path):
    result = CliRunner().invoke(main, ["model", "lags", str(DEFAULT_MODEL), "--data",
                                       str(tmp_path)])
    assert result.exit_code == 1
    assert "no episode_*.npz" in result.output
