"""The control clock: the paper's 400 Hz, read by every service's configuration."""

from __future__ import annotations

from vaeloco.services.planner.expert import ExpertPlannerConfig
from vaeloco.services.planner.stand import StandPlannerConfig
from vaeloco.services.sim.core import SimConfig
from vaeloco.services.wbc.config import WbcConfig
from vaeloco.shared import clock


def test_the_clock_is_the_papers():
    assert clock.CONTROL_RATE_HZ == 400.0 and clock.TICK_S == 0.0025
    assert clock.HORIZON_ROWS == 20 and clock.ticks_in(1.5) == 600


def test_every_config_takes_the_clock():
    assert SimConfig().control_rate_hz == clock.CONTROL_RATE_HZ
    assert WbcConfig().control_rate_hz == clock.CONTROL_RATE_HZ
    assert StandPlannerConfig().horizon == ExpertPlannerConfig().horizon == clock.HORIZON_ROWS
