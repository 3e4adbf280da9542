"""Open-loop decoding: a tiny checkpoint decodes and plots; acceptance on the shipped models."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.test_train import synthetic_dataset, tiny
from vaeloco.decode import contact_timing, decode_open_loop
from vaeloco.model_info import model_info
from vaeloco.shared.clock import TICK_S
from vaeloco.shared.model_paths import MODELS_DIR
from vaeloco.shared.vae_model import load_model
from vaeloco.train import train

SHIPPED = ("anymal_b_l125_w256", "anymal_b_l6_w128")
RATE_HZ = 400.0
DATA_SWING_S = 0.5  # the expert dataset's swing (paper §IV-A)


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("decode")
    data = synthetic_dataset(root / "data", episodes=3, seconds=4.0)
    return train(data, root / "tiny", tiny(steps=150, eval_every=150, checkpoint_every=150),
                 work_dir=root / "work", progress=False)


def test_decode_runs_and_plots(tiny_model: Path, tmp_path) -> None:
    png = tmp_path / "gait.png"
    result = decode_open_loop(tiny_model, swing_s=0.3, stance_s=0.05, seconds=1.5, plot=png)
    ticks = 600
    assert result.q_rad.shape == (ticks, 12) and result.contact_prob.shape == (ticks, 4)
    assert result.drive.shape == result.t_s.shape == (ticks,)
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    info = load_model(tiny_model).latent
    d = info.drive_dim
    np.testing.assert_allclose(result.z[:, d], info.drive_offset + info.drive_sign * result.drive,
                               rtol=0, atol=1e-12)
    others = np.delete(result.z, d, axis=1)
    assert (others == others[0]).all()  # only the drive dim moves
    assert np.isfinite(result.q_rad).all()


def test_amplitude_zero_decodes_a_constant_pose(tiny_model: Path) -> None:
    result = decode_open_loop(tiny_model, swing_s=0.3, stance_s=0.05, amplitude=0.0, seconds=1.0)
    assert (result.drive == 0.0).all()
    np.testing.assert_array_equal(result.q_rad, np.broadcast_to(result.q_rad[0], (400, 12)))


def test_model_info_lists_dims_and_card(tiny_model: Path) -> None:
    text = model_info(tiny_model)
    assert "drive dim:" in text and "trot dim:" in text and '"steps": 150' in text


def test_contact_timing_on_a_known_schedule() -> None:
    swing, stance = 40, 10
    prob = np.ones((20 + 4 * (swing + stance), 4))
    k = 20
    for pair in (0, 1, 0, 1):
        legs = (0, 3) if pair == 0 else (1, 2)
        prob[k:k + swing, list(legs)] = 0.1
        k += swing + stance
    timing = contact_timing(prob, RATE_HZ)
    assert timing["swing_s"] == [swing / RATE_HZ] * 4
    assert timing["swing_pairs"] == [0, 1, 0, 1] and timing["alternating"]
    assert timing["full_support_s"] == [stance / RATE_HZ] * 3
    assert timing["onset_interval_s"] == pytest.approx([(swing + stance) / RATE_HZ] * 3)
    assert timing["non_diagonal_fraction"] == 0.0


# --- acceptance: the shipped checkpoints ------------------------------------------------------

def shipped(name: str) -> Path:
    path = MODELS_DIR / name / "model.pt"
    if not path.exists():
        pytest.skip(f"shipped checkpoint {path} is missing (train it: see models/README.md)")
    return path


SWINGS_S = (0.5, 0.3, 0.15)
STANCE_S = 0.075


def timing_of(path: Path, swing_s: float, stance_s: float = STANCE_S,
              calibrated: bool = True) -> dict:
    """Predicted contact timing of ~8 swings decoded open loop (fixed mode)."""
    result = decode_open_loop(path, swing_s=swing_s, stance_s=stance_s,
                              seconds=8 * (swing_s + stance_s) + 1.0, calibrated=calibrated)
    return contact_timing(result.contact_prob)


def min_full_support_s(path: Path, swing_s: float) -> float:
    """The shortest full support a checkpoint's calibrated drive can give at ``swing_s``: the
    time its drive spends inside the predictor's full-support band around a multiple of pi."""
    info = load_model(path).latent
    calibration = info.drive_calibration()
    return calibration.crossing_ticks(0, 1, swing_s, info.drive_amplitude) / 400.0


@pytest.mark.parametrize("name", SHIPPED)
@pytest.mark.parametrize("swing_s", SWINGS_S)
def test_shipped_swings_alternate_at_the_commanded_cadence(name: str, swing_s: float) -> None:
    """Diagonal pairs alternate, the two feet of a pair lift and land together (other contact
    patterns than a diagonal pair's swing or full support for < 6 % of the time: a few ticks at
    each transition), and one pair's swing onset follows the other's after swing + stance (+ the
    few transition ticks, within 5 %)."""
    timing = timing_of(shipped(name), swing_s)
    assert timing["alternating"] and len(timing["swing_s"]) >= 6, timing
    assert timing["non_diagonal_fraction"] < 0.06, timing
    full_s = max(STANCE_S, min_full_support_s(shipped(name), swing_s))
    assert np.mean(timing["onset_interval_s"]) == pytest.approx(swing_s + full_s, rel=0.05)


@pytest.mark.parametrize("name", SHIPPED)
@pytest.mark.parametrize("swing_s", SWINGS_S)
def test_shipped_swing_duration_within_10_percent(name: str, swing_s: float) -> None:
    """Issue acceptance: every predicted swing lasts the commanded swing_s within 10 %."""
    timing = timing_of(shipped(name), swing_s)
    assert len(timing["swing_s"]) >= 6, timing
    assert np.array(timing["swing_s"]) == pytest.approx(swing_s, rel=0.10), timing


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_uncalibrated_swing_is_the_calibrations_fraction(name: str) -> None:
    """Why the calibration: with eqs. 7-9 as written the predicted swing is a fixed fraction of
    the commanded one (< 0.95 of it, the same within 10 % across 0.5, 0.3, 0.15 s), and that
    fraction is the one the checkpoint's calibration derives from its swing thresholds
    (mean of f_A and f_B at the dataset amplitude, within 3 %)."""
    path = shipped(name)
    info = load_model(path).latent
    calibration = info.drive_calibration()
    assert calibration is not None
    expected = np.mean([calibration.swing_fraction(p, info.drive_amplitude) for p in (0, 1)])
    ratios = [np.mean(timing_of(path, s, calibrated=False)["swing_s"]) / s for s in SWINGS_S]
    assert max(ratios) < 0.95 and max(ratios) / min(ratios) <= 1.10, ratios
    assert np.mean(ratios) == pytest.approx(expected, rel=0.03), (ratios, expected)


TWO_TICKS_S = 2 * TICK_S + 1e-9  # two ticks, inclusive (durations are whole ticks)


@pytest.mark.parametrize("name", SHIPPED)
@pytest.mark.parametrize("swing_s", SWINGS_S)
def test_shipped_stance_gives_full_support_of_that_length(name: str, swing_s: float) -> None:
    """Commanded stance 0.075 s and 0.2 s give full-support phases of that length (within 5 ms,
    two ticks); stance 0 still keeps a short full support (the band crossing, > 0 as in the
    paper's 19.4 ms, §VI-E) shorter than 0.075 s. A stance shorter than the model's band
    crossing (``min_full_support_s``: the drive passes through the predictor's full-support band
    in that time, whatever the hold) gives that crossing instead."""
    path = shipped(name)
    crossing_s = min_full_support_s(path, swing_s)
    full = {s: timing_of(path, swing_s, s)["full_support_s"] for s in (0.0, 0.075, 0.2)}
    for stance_s in (0.075, 0.2):
        assert len(full[stance_s]) >= 6, full
        expected_s = max(stance_s, crossing_s)
        assert np.array(full[stance_s]) == pytest.approx(expected_s, abs=TWO_TICKS_S), full
    assert full[0.0] and np.mean(full[0.0]) > 0.0, full
    assert np.mean(full[0.0]) == pytest.approx(crossing_s, abs=0.005), (full, crossing_s)


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_amplitude_zero_stands(name: str) -> None:
    result = decode_open_loop(shipped(name), swing_s=0.3, stance_s=0.075, amplitude=0.0,
                              seconds=2.0)
    assert (result.contact_prob > 0.5).all()
    assert np.ptp(result.q_rad, axis=0).max() == 0.0


@pytest.mark.parametrize("name", SHIPPED)
@pytest.mark.parametrize("swing_s", [0.5, 0.3, 0.15])
def test_shipped_joint_trajectories_are_smooth(name: str, swing_s: float) -> None:
    """Finite-difference jerk of the decoded joints (400 Hz) no larger than the 99.9th percentile
    of the expert data's measured joint jerk (card), time-scaled to the commanded cadence
    ((0.5 s / swing)^3, the dataset's swing §IV-A)."""
    path = shipped(name)
    reference = load_model(path).card["data_q_jerk_radps3"]
    result = decode_open_loop(path, swing_s=swing_s, stance_s=0.075, seconds=3.0)
    q = result.q_rad
    jerk = np.abs(np.diff(q, n=3, axis=0)) * RATE_HZ ** 3
    assert np.isfinite(jerk).all() and np.ptp(q, axis=0).max() > 0.05  # finite, and it moves
    bound = reference["p999"] * (DATA_SWING_S / swing_s) ** 3
    assert jerk.max() <= bound, (jerk.max(), bound)


def test_feedback_mode_runs(tiny_model: Path) -> None:
    result = decode_open_loop(tiny_model, swing_s=0.3, stance_s=0.05, seconds=0.5,
                              mode="feedback")
    assert result.q_rad.shape == (200, 12) and np.isfinite(result.q_rad).all()
    with pytest.raises(ValueError):
        decode_open_loop(tiny_model, seconds=0.1, mode="nope")
