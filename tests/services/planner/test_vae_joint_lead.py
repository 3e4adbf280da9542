"""The VAE planner's joint lead (ours, off by default): the decoded joint angles the swing feet
track taken ``joint_lead_s`` ahead in the decoded horizon. Measured in closed loop (lockstep) by
the evaluation's own swing rows, on the time-scaled 6/128 with the paper's recipe and its cadence
map (BENCHMARKS.md, "Where the trot lag's drift comes from")."""

from __future__ import annotations

import pytest

from tests.test_evaluate import TIMESCALED_MODEL
from vaeloco.evaluate import EvaluationConfig, swing_row
from vaeloco.services.planner.vae_planner import VaePlannerConfig


@pytest.mark.parametrize("swing_s", [0.3125, 0.25])
def test_a_joint_lead_puts_the_encoders_trot_in_quadrature_with_the_drive(swing_s: float) -> None:
    """30 ms ahead: the encoder's trot dim 90 ± 30° from the written drive (without the lead
    76 / 46° at 0.3125 / 0.25 s in this quick run: the robot's swings lag the drive), the
    swing still within 15 % of the command, measured from the robot's contacts."""
    config = EvaluationConfig.quick(recipe="paper", cadence_map=True, joint_lead_s=0.03)
    row = swing_row(TIMESCALED_MODEL, config, swing_s)
    assert row["fell"] is None and abs(row["error"]) < 0.15, row
    assert abs(row["trot_lag_deg"] - 90.0) <= 30.0, row


def test_a_joint_lead_outside_the_decoded_horizon_is_refused() -> None:
    with pytest.raises(ValueError, match="joint_lead_s"):
        VaePlannerConfig(joint_lead_s=0.06)
    with pytest.raises(ValueError, match="joint_lead_s"):
        VaePlannerConfig(joint_lead_s=-0.01)
