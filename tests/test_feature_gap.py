"""The feature-gap profile measures what it says: a feature's oscillation at the gait frequency,
its phase referred to the robot's swings, and its mean, in the checkpoint's standardised units."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vaeloco.feature_gap import compare, gait_profile
from vaeloco.shared.clock import CONTROL_RATE_HZ
from vaeloco.shared.features import FEATURE_NAMES, FEATURE_SLICES, STATE_DIM, FeatureStats


def trot_contacts(freq_hz: float, seconds: float) -> np.ndarray:
    """(T, 4) contacts of a trot: pair A (LF, RH) swings in the first 40 % of each cycle, pair B
    (RF, LH) from 50 to 90 %."""
    t_s = np.arange(round(seconds * CONTROL_RATE_HZ)) / CONTROL_RATE_HZ
    phase = (t_s * freq_hz) % 1.0
    a_swing, b_swing = phase < 0.4, (phase >= 0.5) & (phase < 0.9)
    contact = np.ones((t_s.size, 4))
    contact[a_swing, 0] = contact[a_swing, 3] = 0.0
    contact[b_swing, 1] = contact[b_swing, 2] = 0.0
    return contact


def test_the_profile_recovers_a_features_amplitude_phase_and_mean() -> None:
    freq_hz = 2.0
    contact = trot_contacts(freq_hz, 6.0)
    t_s = np.arange(contact.shape[0]) / CONTROL_RATE_HZ
    stats = FeatureStats(mean=np.full(STATE_DIM, 3.0), std=np.full(STATE_DIM, 0.5))
    # pair A's swing is centred at 0.2 of the cycle: the swing sign's fundamental peaks there
    swing_centre_s = 0.2 / freq_hz
    standardised = np.zeros((t_s.size, STATE_DIM))
    standardised[:, 7] = 0.25 + 0.8 * np.cos(2 * np.pi * freq_hz * (t_s - swing_centre_s)
                                             - math.radians(60.0))
    profile = gait_profile(stats, stats.unstandardise(standardised), contact)
    assert profile.gait_frequency_hz == pytest.approx(freq_hz, rel=1e-3)
    assert abs(profile.oscillation[7]) == pytest.approx(0.8, rel=0.02)
    assert math.degrees(np.angle(profile.oscillation[7])) == pytest.approx(-60.0, abs=2.0)
    assert profile.mean[7] == pytest.approx(0.25, abs=0.01)
    assert np.abs(profile.oscillation[np.arange(STATE_DIM) != 7]).max() < 1e-9
    assert profile.in_air_fraction == pytest.approx(0.4, abs=0.01)

    shifted = standardised.copy()
    shifted[:, 30] += 1.5  # one feature's mean moves, no oscillation changes
    gap = compare(profile, gait_profile(stats, stats.unstandardise(shifted), contact), top=1)
    assert gap["largest_mean_gaps"][0]["feature"] == FEATURE_NAMES[30]
    assert gap["mean_gap_rms"] == pytest.approx(1.5 / math.sqrt(STATE_DIM), rel=1e-6)
    assert gap["oscillation_gap_rms"] == pytest.approx(0.0, abs=1e-9)


def test_the_reported_names_are_the_features_own_in_block_order() -> None:
    assert len(FEATURE_NAMES) == STATE_DIM
    blocks = {"q": "q_", "ee": "ee_", "tau": "tau_", "lambda": "lambda_", "cdot": ("v_", "w_"),
              "dc": "dc_"}
    for block, cut in FEATURE_SLICES.items():
        assert all(name.startswith(blocks[block]) for name in FEATURE_NAMES[cut]), block
