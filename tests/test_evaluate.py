"""`vaeloco evaluate`: the phase-lag fit on known signals, and a short closed-loop evaluation of
the shipped checkpoint whose rows are measured from the sim."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from vaeloco.evaluate import (
    EvaluationConfig,
    dataset_trot_lag_deg,
    evaluate,
    stand_and_resume_row,
    summary_row,
    swing_row,
    trot_phase_lag,
    twist_row,
    walking_range,
    write_evaluation,
)
from vaeloco.shared.model_paths import DEFAULT_MODEL
from vaeloco.shared.vae_model import LatentInfo


@pytest.mark.parametrize("lag_deg", [90.0, -90.0, 30.0, 170.0])
def test_phase_lag_fit_recovers_a_known_lag(lag_deg: float) -> None:
    rng = np.random.default_rng(0)
    # a drive phase that holds at multiples of pi (full support), as the drive signal's does
    phase = np.cumsum(np.where(rng.random(4000) < 0.8, 0.02, 0.0))
    trot = 0.9 * np.sin(phase + math.radians(lag_deg)) + 0.3 + 0.05 * rng.standard_normal(4000)
    fit = trot_phase_lag(phase, trot)
    assert fit["lag_deg"] == pytest.approx(lag_deg, abs=2.0)
    assert fit["amplitude"] == pytest.approx(0.9, rel=0.05) and fit["r2"] > 0.9


@pytest.mark.parametrize("drive_sign", [1.0, -1.0])
def test_the_datasets_lag_is_referred_to_the_drive_phase_as_the_closed_loop_one(drive_sign):
    """Discovery phases the trot dim against z[d]; the closed loop against phi. With z[d] =
    offset + sign A sin^3(phi) and trot = sin(phi - 90°), both must give -90°."""
    freq_hz, rate_hz = 1.2, 400.0
    t_s = np.arange(8000) / rate_hz
    phase = 2.0 * np.pi * freq_hz * t_s
    z_drive = 0.1 + drive_sign * 1.5 * np.sin(phase) ** 3
    trot = np.sin(phase - np.pi / 2)
    fourier = np.exp(-2j * np.pi * freq_hz * t_s)  # as shared.vae_latent phases the dims
    c_drive = 2.0 * ((z_drive - z_drive.mean()) * fourier).mean()
    c_trot = 2.0 * ((trot - trot.mean()) * fourier).mean()
    latent = LatentInfo(drive_dim=0, trot_dim=1, drive_sign=drive_sign, drive_offset=0.1,
                        drive_amplitude=1.5, trot_amplitude=1.0,
                        trot_phase_rad=float(np.angle(c_trot * np.conj(c_drive))),
                        gait_frequency_hz=freq_hz, z_nominal=[0.0, 0.0],
                        posterior_var=[0.1, 0.1], mean_var=[1.0, 1.0])
    assert dataset_trot_lag_deg(latent) == pytest.approx(-90.0, abs=1.0)
    assert trot_phase_lag(phase, trot)["lag_deg"] == pytest.approx(-90.0, abs=1.0)


def test_walking_range_is_the_unbroken_run_around_the_datasets_cadence() -> None:
    walks = {0.6: True, 0.5: True, 0.4: True, 0.3125: False, 0.25: True, 0.125: True}
    rows = [{"swing_s": s, "walks": w} for s, w in walks.items()]
    assert walking_range(rows) == [0.4, 0.6]
    rows[1]["walks"] = False  # the dataset's own cadence fails: no range
    assert walking_range(rows) is None


def test_short_evaluation_measures_the_shipped_model(tmp_path) -> None:
    config = EvaluationConfig.quick(swings_s=(0.5, 0.25))
    result = evaluate(DEFAULT_MODEL, config, progress=False)
    by_swing = {row["swing_s"]: row for row in result["swings"]}
    for swing_s in (0.5, 0.25):
        row = by_swing[swing_s]
        assert row["fell"] is None and row["swings"] >= 4
        assert abs(row["measured_swing_s"] / swing_s - 1.0) < 0.2, row
    assert result["walks_swing_range_s"] == [0.25, 0.5]
    assert result["stand_and_resume"]["stands"] and result["stand_and_resume"]["resumes"]
    assert result["vx"]["measured"] > 0.15 and result["wz"]["measured"] > 0.2
    height = result["swing_height"]  # the shipped model walks on at 0.8× of its amplitude
    assert height["fell"] is None and height["swings"] >= 4, height
    assert 0.01 < height["apex_m"] < 0.2 and 0.01 < height["apex_full_amplitude_m"] < 0.2, height
    row = summary_row(result)
    assert "| quadrature | 0.25–0.5 |" in row and row.count("|") == 12
    assert row.endswith(" mm |"), row
    path = write_evaluation(result, tmp_path)
    assert json.loads(path.read_text())["config"]["recipe"] == "quadrature"
    assert (tmp_path / "evaluation.md").read_text().startswith("# Closed-loop evaluation")
    assert (tmp_path / "evaluation.png").stat().st_size > 10_000


# The 6/128 model trained on expert data at four cadences (`vaeloco dataset --swings`, 20k steps):
# the deviation from the paper's one-cadence dataset under which its own recipe walks.
CADENCES_MODEL = (Path(__file__).resolve().parents[1]
                  / "training/anymal_b_l6_w128_cadences/milestones/step_0020000/model.pt")


def test_the_paper_recipe_walks_the_fast_cadences_on_the_several_cadence_model() -> None:
    """Paper recipe (z[d] written, the encoder gives the rest): the gait follows the drive at
    0.25 s and 0.15 s, where the one-cadence model's shank hits the ground (BENCHMARKS.md). Only
    the evaluation's rows asserted here run (each row is a fresh closed loop from the stand,
    which trots at the dataset's 0.5 s first)."""
    config = EvaluationConfig.quick(recipe="paper")
    for swing_s in (0.25, 0.15):
        row = swing_row(CADENCES_MODEL, config, swing_s)
        assert row["fell"] is None and row["swings"] >= 4, row
        assert abs(row["measured_swing_s"] / swing_s - 1.0) < 0.2, row
    stand = stand_and_resume_row(CADENCES_MODEL, config)
    assert stand["stands"] and stand["resumes"], stand
    assert twist_row(CADENCES_MODEL, config, "vx")["measured"] > 0.2
    assert twist_row(CADENCES_MODEL, config, "wz")["measured"] > 0.3


def test_asking_for_a_cadence_map_that_is_not_there_is_a_usage_error(tmp_path) -> None:
    from click.testing import CliRunner

    from vaeloco.cli import main

    model = tmp_path / "model.pt"
    model.write_bytes(DEFAULT_MODEL.read_bytes())
    result = CliRunner().invoke(main, ["evaluate", str(model), "--recipe", "paper",
                                       "--cadence-map", "--quick", "--out", str(tmp_path / "e")])
    assert result.exit_code == 2
    assert "calibrate-cadence" in result.output
    assert not (tmp_path / "e").exists()


# The 6/128 trained on the four cadences time-scaled (`--stances`: full support 15 % of the swing
# at each, 20k steps), with its measured cadence map beside it (`vaeloco calibrate-cadence`).
TIMESCALED_MODEL = (Path(__file__).resolve().parents[1]
                    / "training/anymal_b_l6_w128_timescaled/milestones/step_0020000/model.pt")


def test_the_paper_recipe_with_the_cadence_map_walks_the_papers_sweep() -> None:
    """Paper recipe + the measured cadence map, lockstep: the measured swing within 15 % of the
    command over 312.5 -> 125 ms, full support at stance 0 (swing 125 ms) within the paper's
    ≤ 25 ms, stand and resume, no fall anywhere (BENCHMARKS.md, "Time-scaled cadences")."""
    config = EvaluationConfig.quick(recipe="paper", cadence_map=True,
                                    swings_s=(0.3125, 0.25, 0.15, 0.125),
                                    swing_height_fraction=None)
    result = evaluate(TIMESCALED_MODEL, config, progress=False)
    assert "swing_height" not in result  # the row asked away (its own test: the shipped model)
    for row in result["swings"]:
        assert row["fell"] is None and row["swings"] >= 4, row
        assert abs(row["measured_swing_s"] / row["swing_s"] - 1.0) < 0.15, row
        # Where the trot lag's drift comes from: the encoder's drive dim follows the robot's
        # measured swings (both 17-63° behind the written drive here, within 12° of each other)
        assert abs(math.remainder(row["encoder_drive_lag_deg"]
                                  - row["robot_swing_lag_deg"], 360.0)) < 15.0, row
        assert row["robot_swing_lag_deg"] < 0.0, row  # the robot behind the drive, not ahead
        assert math.isfinite(row["plan_swing_lag_deg"]), row  # and where its plan was
    fastest = result["stance_0_fastest"]
    assert fastest["fell"] is None and fastest["swing_s"] == 0.125
    assert fastest["full_support_median_s"] <= 0.025, fastest
    assert result["stand_and_resume"]["stands"] and result["stand_and_resume"]["resumes"]
    assert result["mid_swing_change"]["fell"] is None
    assert result["vx"]["fell"] is None and result["wz"]["fell"] is None



def test_the_evaluation_takes_every_planner_deviation_and_records_it():
    """`vaeloco evaluate` hands each of the CLI's deviations to its config; the recorded config
    gives them back (a deviation the config lacks made the command fail before it ran)."""
    import dataclasses

    from vaeloco.evaluate import EvaluationConfig
    from vaeloco.services.planner.recipe import Deviations

    every = Deviations(cadence_map=True, joint_lead_s=0.015, twist_feedback_per_s=1.0,
                       stand_at_zero_amplitude=True, latent_cutoff_hz=40.0)
    config = EvaluationConfig(recipe="paper", **every.as_dict())
    assert config.deviations == every
    assert Deviations.from_mapping(dataclasses.asdict(config)) == every
