"""A sim reset takes effect in the planner at the first state at the reset pose."""

from __future__ import annotations

import math

import numpy as np

from vaeloco.services.planner.reset_watch import ResetWatch
from vaeloco.shared.geometry import quat_from_yaw
from vaeloco.shared.messages import Reset, RobotState


def state(k: int, x: float, y: float, yaw: float) -> RobotState:
    return RobotState(k=k, t=k / 400, seq=k, base_pos_world=np.array([x, y, 0.5]),
                      base_quat_world=quat_from_yaw(yaw), base_twist_base=np.zeros(6),
                      q=np.zeros(12), qd=np.zeros(12), tau=np.zeros(12),
                      foot_pos_base=np.zeros(12), foot_force_world=np.zeros(12),
                      contact=np.ones(4))


def test_states_in_flight_from_before_the_reset_do_not_trigger_it():
    watch = ResetWatch()
    assert not watch.due(state(10, 0.0, 0.0, 0.0))  # nothing pending
    watch.request(Reset(x_m=1.0, y_m=-0.5, yaw_rad=math.pi))
    assert not watch.due(state(11, 0.3, 0.0, 0.0))  # the old pose, published before the reset
    assert not watch.due(state(12, 1.0, -0.5, 0.0))  # right place, wrong heading
    assert watch.due(state(14, 1.01, -0.49, -math.pi + 0.02))  # at the reset pose (yaw wraps)
    assert not watch.due(state(15, 1.0, -0.5, math.pi))  # once only
    assert watch.stale(state(13, 0.3, 0.0, 0.0)) and not watch.stale(state(14, 1.0, -0.5, 3.1))
