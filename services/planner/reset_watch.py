"""When a ``sim/reset`` reaches the planner: at the first state that shows it.

The reset goes to the sim and the planner at once, and states the sim published before it
applied the reset may still be on their way; a planner reset on the message alone could capture
the old pose as its new stance. The reset takes effect at the first state at the reset pose
(the sim puts the robot exactly there, standing still), and states older than that one are not
planned any more.
"""

from __future__ import annotations

import math

from vaeloco.shared.geometry import roll_pitch_yaw, wrap_angle
from vaeloco.shared.messages import Reset, RobotState

MATCH_M = 0.05  # base xy within this of the reset's (x, y) [m] (ours: a standing robot drifts mm)
MATCH_RAD = 0.1  # base yaw within this of the reset's yaw [rad]


class ResetWatch:
    """A pending reset, applied by :meth:`due` to the state stream."""

    def __init__(self) -> None:
        self._pending: Reset | None = None
        self.applied_k = -1  # tick of the state the last reset took effect at

    def request(self, reset: Reset) -> None:
        self._pending = reset

    def due(self, state: RobotState) -> bool:
        """True once, at the first state at the pending reset's pose."""
        reset = self._pending
        if reset is None:
            return False
        dx, dy = state.base_pos_world[0] - reset.x_m, state.base_pos_world[1] - reset.y_m
        yaw = float(roll_pitch_yaw(state.base_quat_world)[2])
        if math.hypot(dx, dy) > MATCH_M or abs(wrap_angle(yaw - reset.yaw_rad)) > MATCH_RAD:
            return False
        self._pending = None
        self.applied_k = state.k
        return True

    def stale(self, state: RobotState) -> bool:
        """Whether ``state`` is from before the last reset took effect."""
        return state.k < self.applied_k
