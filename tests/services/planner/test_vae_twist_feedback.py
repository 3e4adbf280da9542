"""The VAE planner's twist feedback (ours, off by default): the decoder's action is the commanded
twist plus the integral of the commanded minus the measured base twist. Measured in closed loop
(lockstep) by the evaluation's own twist rows on the shipped default model and recipe, which
plans short of a steady vx command (BENCHMARKS.md, "Twist feedback")."""

from __future__ import annotations

import numpy as np
import pytest

from tests.services.planner.test_expert_units import stand_state
from vaeloco.evaluate import EvaluationConfig, twist_row
from vaeloco.services.planner.vae_planner import (
    MAX_TWIST_CORRECTION,
    VaePlanner,
    VaePlannerConfig,
)
from vaeloco.shared.messages import GaitParams
from vaeloco.shared.model_paths import DEFAULT_MODEL
from vaeloco.shared.robots import get_robot


def test_without_feedback_the_robot_walks_short_of_vx_and_with_it_within_5_percent() -> None:
    """vx 0.3 m/s at swing 0.25 s: -13.6 % without the feedback in this quick run, -0.6 % with
    a gain of 1/s (the mean base velocity over the last 2.5 s, measured by the sim)."""
    plain = twist_row(DEFAULT_MODEL, EvaluationConfig.quick(), "vx")  # action = the command
    fed = twist_row(DEFAULT_MODEL, EvaluationConfig.quick(twist_feedback_per_s=1.0), "vx")
    assert plain["fell"] is None and fed["fell"] is None
    assert plain["error"] < -0.05, plain
    assert abs(fed["error"]) < 0.05, fed


def test_the_correction_is_clipped_and_held_at_zero_while_standing() -> None:
    planner = VaePlanner(VaePlannerConfig(twist_feedback_per_s=5.0), get_robot("anymal_b"))
    state = stand_state("anymal_b")  # measured twist zero
    walking = GaitParams(amplitude=1.0, vx=0.5, wz=0.5)
    for _ in range(4000):  # 10 s of a robot that does not move
        action = planner.action(state, walking)
    np.testing.assert_allclose(planner.twist_correction, [0.2, 0.0, 0.3])
    np.testing.assert_allclose(action, [0.5 + MAX_TWIST_CORRECTION[0], 0.0,
                                        0.5 + MAX_TWIST_CORRECTION[2]])
    standing = GaitParams(amplitude=0.0, vx=0.5)
    np.testing.assert_allclose(planner.action(state, standing), [0.5, 0.0, 0.0])


def test_a_gain_out_of_range_is_refused() -> None:
    with pytest.raises(ValueError, match="twist_feedback_per_s"):
        VaePlannerConfig(twist_feedback_per_s=-1.0)
    with pytest.raises(ValueError, match="twist_feedback_per_s"):
        VaePlannerConfig(twist_feedback_per_s=50.0)
