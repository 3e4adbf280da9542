"""The robot interface: everything the sim service needs from a robot, simulated or real.

The MuJoCo backend implements it; a driver for a real ANYmal would implement the same calls
(measure, step with drive set-points, reset, the non-foot ground contacts, and — for a
simulator only — push) and nothing else in the system would change, because every other
service sees only RobotState and JointCommand.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from vaeloco.services.sim.drives import DriveSetpoint
from vaeloco.shared.messages import RobotState


class RobotBackend(Protocol):
    name: str  # registry name, e.g. "anymal_b"
    torque_limit_nm: float
    q_stand: np.ndarray  # nominal standing joint angles, canonical order, rad
    control_dt_s: float  # one control tick, s

    @property
    def time_s(self) -> float:
        """Robot time, s (monotonic across resets)."""
        ...

    def measure(self, k: int, seq: int) -> RobotState:
        """The current measurements as a RobotState stamped with tick ``k`` and ``seq``."""
        ...

    def step(self, setpoint: DriveSetpoint) -> None:
        """Hold ``setpoint`` in the joint drives for one control tick (drive law every substep)."""
        ...

    def push(self, force_world: np.ndarray, duration_s: float) -> None:
        """Apply a force (N, world frame) at the base's centre of mass for ``duration_s``."""
        ...

    def reset(self, x_m: float, y_m: float, yaw_rad: float) -> None:
        """Put the robot in its nominal stance at (x, y) with a yaw, at rest."""
        ...

    def non_foot_ground_contacts(self) -> list[str]:
        """Names of the robot's bodies other than its feet touching the ground (a fall, if
        any; a real robot's driver reports its own fall detection here)."""
        ...
