"""Sim core: the robot backend, its drive supervisor and the tick counter. No I/O.

One call of :meth:`SimCore.step` advances one control tick (2.5 ms at 400 Hz, DESIGN §4). The
Zenoh adapter decides *when* to call it (real time or lockstep); the core decides *what* happens.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from vaeloco.services.sim.drives import DriveConfig, DriveMode, DriveSupervisor
from vaeloco.services.sim.mujoco_robot import MujocoRobot
from vaeloco.services.sim.push_limits import PushLimits, push_limits
from vaeloco.services.sim.robot_interface import RobotBackend
from vaeloco.shared.clock import CONTROL_RATE_HZ
from vaeloco.shared.messages import JointCommand, Push, Reset, RobotState


@dataclass(frozen=True)
class SimConfig:
    """Everything that defines a simulated run; the defaults are the project's standard robot."""

    robot: str = "anymal_b"
    control_rate_hz: float = CONTROL_RATE_HZ
    physics_dt_s: float = 0.0005  # ≤ 1 ms per physics step (DESIGN §4): 5 substeps per tick
    friction: float = 0.8  # ground sliding friction coefficient
    seed: int = 0
    init_joint_noise_rad: float = 0.0  # std of a random offset of the initial joint angles
    drives: DriveConfig = field(default_factory=DriveConfig)
    # What a push may be without fall_test; None: the robot's measured limits.
    push_limits: PushLimits | None = None

    def make_backend(self) -> MujocoRobot:
        return MujocoRobot(self.robot, control_dt_s=1.0 / self.control_rate_hz,
                           physics_dt_s=self.physics_dt_s, friction=self.friction,
                           seed=self.seed, init_joint_noise_rad=self.init_joint_noise_rad)


class SimCore:
    """Ticks a robot backend, choosing drive set-points from the freshest valid command."""

    def __init__(self, config: SimConfig | None = None,
                 backend: RobotBackend | None = None) -> None:
        self.config = config or SimConfig()
        self.backend = backend or self.config.make_backend()
        self.drives = DriveSupervisor(self.backend.q_stand, self.config.drives)
        self.push_limits = self.config.push_limits or push_limits(self.config.robot)
        self.k = 0
        self._seq = 0
        self._last_command_k = -1
        self.state = self.backend.measure(self.k, self._seq)

    @property
    def mode(self) -> DriveMode:
        return self.drives.mode

    def accept_command(self, cmd: JointCommand) -> None:
        """Take a controller command; one for a future tick or older than the last is refused."""
        if cmd.k > self.k:
            raise ValueError(f"command for tick {cmd.k} arrived at tick {self.k} (from the future)")
        if cmd.k < self._last_command_k:
            raise ValueError(f"command for tick {cmd.k} is older than the last one "
                             f"({self._last_command_k})")
        self._last_command_k = cmd.k
        self.drives.accept(cmd, self.backend.time_s)

    @property
    def last_command_k(self) -> int:
        return self._last_command_k

    def check_push(self, push: Push) -> None:
        """Raise MessageError for a push beyond the survivable limits that is no fall test."""
        self.push_limits.check(push)

    def push(self, push: Push) -> None:
        """Apply a push from the next step on (refused as :meth:`check_push` says)."""
        self.check_push(push)
        self.backend.push(np.asarray(push.force_world), push.duration_s)

    def reset(self, reset: Reset) -> None:
        """Back to the nominal stance; the drives return to freeze until commands flow again."""
        self.backend.reset(reset.x_m, reset.y_m, reset.yaw_rad)
        self.drives.freeze()
        self.state = self.backend.measure(self.k, self._seq)

    def step(self) -> tuple[RobotState, list[str]]:
        """Advance one tick; returns the new state and what changed that a person should know."""
        events = []
        setpoint, entered = self.drives.setpoint(self.backend.time_s)
        if entered is DriveMode.HOLD:
            events.append(f"commands stale for > {1e3 * self.config.drives.stale_after_s:.0f} ms "
                          f"(last for tick {self._last_command_k}): drives hold the pose for "
                          f"{self.config.drives.hold_s:g} s")
        elif entered is DriveMode.DAMPING:
            events.append(f"no commands for {self.config.drives.hold_s:g} s after tick "
                          f"{self._last_command_k}: drives in damping")
        self.backend.step(setpoint)
        self.k += 1
        self._seq += 1
        self.state = self.backend.measure(self.k, self._seq)
        return self.state, events
