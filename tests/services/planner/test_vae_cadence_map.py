"""The VAE planner with a cadence map drives at the map's swing: measured on the robot's own
contacts in closed loop (lockstep), on a copy of the shipped checkpoint with a map that says the
robot swings twice as long as the drive."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from vaeloco import gait_metrics
from vaeloco.loops import vae_loop
from vaeloco.services.planner.vae_planner import VaePlannerConfig
from vaeloco.shared.cadence_map import CadenceMap, cadence_map_path
from vaeloco.shared.clock import TICK_S
from vaeloco.shared.messages import PlannerLatent, decode, encode
from vaeloco.shared.model_paths import DEFAULT_MODEL, file_sha256


def measured_swing_s(config: VaePlannerConfig, swing_s: float,
                     drive_override_s: float | None = None) -> float:
    return measured_and_drive_swing_s(config, swing_s, drive_override_s)[0]


def measured_and_drive_swing_s(config: VaePlannerConfig, swing_s: float,
                               drive_override_s: float | None = None) -> tuple[float, float]:
    """The robot's median swing over the last 3 of 6 s, and the drive's swing as the
    planner/latent message of the last plan says it (which also names the deviations)."""
    loop = vae_loop("anymal_b", planner_config=config)
    loop.planner.drive_swing_override_s = drive_override_s
    loop.request(amplitude=loop.planner.latent.drive_amplitude, swing_s=swing_s)
    contact = []
    for k in range(round(6.0 / TICK_S)):
        tick = loop.step()
        if k * TICK_S >= 3.0:
            contact.append(np.asarray(tick.next_state.contact, dtype=float))
    assert loop.fall_reason() is None
    latent = decode(encode(loop.planner.latent_message(seq=1)), PlannerLatent)
    assert latent.deviations == ("cadence map" if config.cadence_map else "")
    return (float(np.median(gait_metrics.swing_durations_s(np.asarray(contact), TICK_S))),
            latent.drive_swing_s)


def test_the_planner_drives_at_the_maps_swing(tmp_path) -> None:
    model = tmp_path / DEFAULT_MODEL.name
    shutil.copy(DEFAULT_MODEL, model)
    halving = CadenceMap(drive_swings_s=(0.1, 0.3), measured_swings_s=(0.2, 0.6))
    cadence_map_path(model, "quadrature").write_text(
        json.dumps(halving.to_json("quadrature", file_sha256(model))))
    mapped = VaePlannerConfig(model_path=model, recipe="quadrature", cadence_map=True)
    measured, drive = measured_and_drive_swing_s(mapped, 0.5)
    assert measured == pytest.approx(0.25, rel=0.15)
    assert drive == pytest.approx(0.25)  # what the log carries: the map's drive swing
    plain = VaePlannerConfig(model_path=model, recipe="quadrature")
    measured, drive = measured_and_drive_swing_s(plain, 0.5)
    assert measured == pytest.approx(0.5, rel=0.15) and drive == pytest.approx(0.5)


def test_without_a_map_the_planner_refuses_to_start(tmp_path) -> None:
    model = tmp_path / DEFAULT_MODEL.name
    shutil.copy(DEFAULT_MODEL, model)
    with pytest.raises(ValueError, match="calibrate-cadence"):
        vae_loop("anymal_b", planner_config=VaePlannerConfig(model_path=model, recipe="paper",
                                                             cadence_map=True))


def test_the_calibrations_override_drives_whatever_the_command() -> None:
    """What ``vaeloco calibrate-cadence`` measures with: the drive at a fixed swing."""
    config = VaePlannerConfig(recipe="quadrature")
    assert measured_swing_s(config, 0.5, drive_override_s=0.25) == pytest.approx(0.25, rel=0.15)
