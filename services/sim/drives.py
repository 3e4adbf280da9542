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
    HOLD = "hold"  # commands stopped: hold the last commanded pose, easing into the stance
    DAMPING = "damping"  # no commands for the whole hold: pure joint damping, nothing held


@dataclass(frozen=True)
class DriveConfig:
    """Gains of the drives' own modes and their timeouts (ours; typical ANYmal values)."""

    freeze_kp: float = 200.0  # N·m/rad
    freeze_kd: float = 5.0  # N·m·s/rad
    damping_kd: float = 4.0  # N·m·s/rad
    stale_after_s: float = 0.050  # DESIGN: commands older than 50 ms are stale
    # How long the drives hold after the commands stop: long enough for the launcher (or compose)
    # to restart a dead controller (a WBC process is up and commanding again within ≈ 5 s).
    hold_s: float = 20.0
    hold_blend_s: float = 0.5  # from the last commanded pose to the stance, tau_ff to zero


class DriveSupervisor:
    """Chooses the set-point each tick from the mode and the freshest command.

    Starts in FREEZE; the first accepted command switches to COMMAND. If no command arrives for
    ``stale_after_s`` of robot time while in COMMAND, the drives HOLD: PD with the freeze gains
    on the last commanded joint angles, blended into the nominal stance (and the feed-forward
    torque into zero) over ``hold_blend_s``, as a real robot's drives freeze when their controller
    goes silent. A fresh command re-enters COMMAND at once; after ``hold_s`` without one the
    drives fall back to DAMPING and stay there until commands flow again or a reset returns them
    to FREEZE.
    """

    def __init__(self, q_stand: np.ndarray, config: DriveConfig | None = None) -> None:
        self.config = config or DriveConfig()
        n = q_stand.size
        zeros = np.zeros(n)
        self._q_stand = q_stand.copy()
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

    def setpoint(self, t_s: float) -> tuple[DriveSetpoint, DriveMode | None]:
        """Set-point for the tick starting at ``t_s``, and the mode the drives just fell back to
        because commands stopped (HOLD, then DAMPING), or None."""
        entered = None
        held_s = t_s - self._command_t_s - self.config.stale_after_s  # > 0: commands stale
        if self.mode is DriveMode.COMMAND and held_s > 0:
            self.mode = entered = DriveMode.HOLD
        if self.mode is DriveMode.HOLD and held_s > self.config.hold_s:
            self.mode = entered = DriveMode.DAMPING
        if self.mode is DriveMode.COMMAND:
            return self._command, entered
        if self.mode is DriveMode.HOLD:
            return self._hold(held_s), entered
        if self.mode is DriveMode.DAMPING:
            return self._damping, entered
        return self._freeze, entered

    def _hold(self, held_s: float) -> DriveSetpoint:
        blend = min(1.0, max(0.0, held_s / self.config.hold_blend_s))
        last = self._command
        return DriveSetpoint(tau_ff=(1.0 - blend) * last.tau_ff,
                             q_ref=(1.0 - blend) * last.q_ref + blend * self._q_stand,
                             qd_ref=np.zeros_like(last.q_ref), kp=self._freeze.kp,
                             kd=self._freeze.kd)

    def freeze(self) -> None:
        self.mode = DriveMode.FREEZE
        self._command = None
        self._command_t_s = -np.inf
