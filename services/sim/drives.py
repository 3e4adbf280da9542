"""The joint-drive law (DESIGN §4) and the drive supervisor that picks freeze, command or damping.

One implementation of the law, applied by every robot backend at every physics substep:
``tau = clip(tau_ff + kp (q_ref - q) + kd (qd_ref - qd), ±tau_max)``.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from vaeloco.shared.messages import JointCommand


@dataclass(frozen=True)
class DriveSetpoint:
    """Per-joint set-points (canonical order) held by the drives for one control tick."""

    tau_ff: np.ndarray  # N·m
    q_ref: np.ndarray  # rad
    qd_ref: np.ndarray  # rad/s
    kp: np.ndarray  # N·m/rad
    kd: np.ndarray  # N·m·s/rad

    @classmethod
    def from_command(cls, cmd: JointCommand) -> DriveSetpoint:
        return cls(cmd.tau_ff, cmd.q_ref, cmd.qd_ref, cmd.kp, cmd.kd)


def drive_torque(sp: DriveSetpoint, q: np.ndarray, qd: np.ndarray,
                 torque_limit_nm: float) -> np.ndarray:
    """Joint torque the drives apply for measured ``q`` (rad) and ``qd`` (rad/s), saturated."""
    tau = sp.tau_ff + sp.kp * (sp.q_ref - q) + sp.kd * (sp.qd_ref - qd)
    return np.clip(tau, -torque_limit_nm, torque_limit_nm)


class DriveMode(enum.Enum):
    FREEZE = "freeze"  # hold the nominal standing pose with PD (what a real robot boots into)
    COMMAND = "command"  # follow the controller's JointCommand
    DAMPING = "damping"  # commands went stale: pure joint damping, no position holding


@dataclass(frozen=True)
class DriveConfig:
    """Gains of the drives' own modes and the command timeout (ours; typical ANYmal values)."""

    freeze_kp: float = 200.0  # N·m/rad
    freeze_kd: float = 5.0  # N·m·s/rad
    damping_kd: float = 4.0  # N·m·s/rad
    stale_after_s: float = 0.050  # DESIGN: commands older than 50 ms fall back to damping


class DriveSupervisor:
    """Chooses the set-point each tick from the mode and the freshest command.

    Starts in FREEZE; the first accepted command switches to COMMAND; if no command arrives for
    ``stale_after_s`` of robot time while in COMMAND, it falls back to DAMPING and stays there until
    commands flow again (a fresh command re-enters COMMAND) or a reset returns to FREEZE.
    """

    def __init__(self, q_stand: np.ndarray, config: DriveConfig | None = None) -> None:
        self.config = config or DriveConfig()
        n = q_stand.size
        zeros = np.zeros(n)
        self._freeze = DriveSetpoint(zeros, q_stand.copy(), zeros,
                                     np.full(n, self.config.freeze_kp),
                                     np.full(n, self.config.freeze_kd))
        self._damping = DriveSetpoint(zeros, zeros, zeros, zeros,
                                      np.full(n, self.config.damping_kd))
        self.mode = DriveMode.FREEZE
        self._command: DriveSetpoint | None = None
        self._command_t_s = -np.inf

    def accept(self, cmd: JointCommand, t_s: float) -> None:
        """Take a command received at robot time ``t_s`` (s)."""
        self._command = DriveSetpoint.from_command(cmd)
        self._command_t_s = t_s
        self.mode = DriveMode.COMMAND

    def setpoint(self, t_s: float) -> tuple[DriveSetpoint, bool]:
        """Set-point for the tick starting at ``t_s``; the flag is True when it just went stale."""
        went_stale = False
        if self.mode is DriveMode.COMMAND and t_s - self._command_t_s > self.config.stale_after_s:
            self.mode = DriveMode.DAMPING
            went_stale = True
        if self.mode is DriveMode.COMMAND:
            return self._command, went_stale
        if self.mode is DriveMode.DAMPING:
            return self._damping, went_stale
        return self._freeze, went_stale

    def freeze(self) -> None:
        self.mode = DriveMode.FREEZE
        self._command = None
        self._command_t_s = -np.inf
