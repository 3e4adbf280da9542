"""The quadrature phase dims (vaeloco.shared.latent_phase) on the shipped checkpoints."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from vaeloco.shared.latent_phase import LatentPhase
from vaeloco.shared.model_paths import MODELS_DIR
from vaeloco.shared.vae_latent import PAIR_A, PAIR_B
from vaeloco.shared.vae_model import load_model

MODELS = ["anymal_b_l6_w128", "anymal_b_l125_w256"]


@pytest.fixture(scope="module", params=MODELS)
def model(request: pytest.FixtureRequest):
    return load_model(MODELS_DIR / request.param / "model.pt")


def _latent(model, phase_rad: float, amplitude: float) -> np.ndarray:
    """z as the planner writes it: z_nominal, the drive at ``phase_rad``, the phase dims."""
    info = model.latent
    z = np.asarray(info.z_nominal, dtype=float).copy()
    z[info.drive_dim] = info.drive_offset + info.drive_sign * amplitude * math.sin(phase_rad) ** 3
    LatentPhase.from_latent(info).write(z, phase_rad, amplitude)
    return z


def test_finds_the_dims_in_quadrature_with_the_drive(model) -> None:
    phase = LatentPhase.from_latent(model.latent)
    assert len(phase.dims) >= 1
    assert model.latent.drive_dim not in phase.dims
    assert np.all(np.abs(np.abs(phase.lag_rad) - math.pi / 2) < 0.5)  # quadrature


def test_the_written_phase_matches_what_the_encoder_finds_in_the_data(model) -> None:
    """The checkpoint's nominal window (held-out data, the middle of the full support after a
    pair-B swing: phi = 0 mod 2 pi, where the drive starts) encodes near the phase dims written
    at phi = 0, far from those at phi = pi (a wrong sign or lag swaps the two)."""
    phase = LatentPhase.from_latent(model.latent)
    mu, _ = model.encode(model.nominal_window)
    amplitude = model.latent.drive_amplitude
    at_zero = np.linalg.norm(mu[list(phase.dims)] - phase.values(0.0, amplitude))
    at_pi = np.linalg.norm(mu[list(phase.dims)] - phase.values(math.pi, amplitude))
    assert at_zero < 0.6 * at_pi, (at_zero, at_pi)


def test_the_predictor_reads_the_swinging_pair_from_the_written_phase(model) -> None:
    """Mid half-cycle: pair A (LF, RH) in swing for phi = pi/2, pair B for 3 pi/2, the other
    pair in contact; at the hold (phi = 0) all four feet are in contact."""
    amplitude = model.latent.drive_amplitude
    for phase_rad, swinging, standing in ((math.pi / 2, PAIR_A, PAIR_B),
                                          (3 * math.pi / 2, PAIR_B, PAIR_A)):
        contact = model.contacts(_latent(model, phase_rad, amplitude))[0]
        assert (contact[list(swinging)] < 0.5).all(), (phase_rad, contact)
        assert (contact[list(standing)] > 0.5).all(), (phase_rad, contact)
    assert (model.contacts(_latent(model, 0.0, amplitude))[0] > 0.5).all()


def test_an_old_checkpoint_without_phase_statistics_writes_nothing(model) -> None:
    bare = dataclasses.replace(model.latent, extra={})
    phase = LatentPhase.from_latent(bare)
    z = np.zeros(len(bare.z_nominal))
    phase.write(z, 1.0, bare.drive_amplitude)
    assert phase.dims == () and not z.any()
