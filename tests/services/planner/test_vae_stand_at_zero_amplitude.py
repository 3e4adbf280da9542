"""The VAE planner's stance at amplitude 0 (ours, off by default): the plan has all four feet in
stance once the drive amplitude is 0. Measured in closed loop (lockstep) by the evaluation's own
stand-and-resume row on the time-scaled 125/256 (20k steps) with the paper's recipe, the cadence
map and the twist feedback, whose contact predictor keeps planning swings at amplitude 0
(BENCHMARKS.md, "Standing at amplitude 0")."""

from __future__ import annotations

from pathlib import Path

from vaeloco.evaluate import EvaluationConfig, stand_and_resume_row

MODEL = (Path(__file__).resolve().parents[3]
         / "training/anymal_b_l125_w256_timescaled/milestones/step_0020000/model.pt")


def test_without_it_the_robot_steps_on_at_amplitude_0_and_with_it_stands_and_resumes() -> None:
    config = EvaluationConfig.quick(recipe="paper", cadence_map=True, twist_feedback_per_s=1.0)
    plain = stand_and_resume_row(MODEL, config)
    held = stand_and_resume_row(MODEL, EvaluationConfig.quick(
        recipe="paper", cadence_map=True, twist_feedback_per_s=1.0,
        stand_at_zero_amplitude=True))
    # measured from the sim's foot contacts over the last second at amplitude 0
    assert not plain["stands"] and plain["ticks_with_a_foot_up_standing"] > 100, plain
    assert held["stands"] and held["ticks_with_a_foot_up_standing"] == 0, held
    assert held["fell"] is None and held["resumes"], held
    assert abs(held["measured_swing_after_resume_s"] / config.operating_swing_s - 1.0) < 0.15
