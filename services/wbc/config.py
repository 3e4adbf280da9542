"""Configuration of the whole-body controller: constraints, task gains and weights, drive gains."""

from __future__ import annotations

from dataclasses import dataclass, field

from vaeloco.shared.clock import CONTROL_RATE_HZ

FORMULATIONS: tuple[str, ...] = ("weighted", "hierarchy")


@dataclass(frozen=True)
class TaskGains:
    """PD gains of the acceleration-level tasks: a_des = a_ff + kp (x_ref - x) + kd (v_ref - v)."""

    base_pos_kp: tuple[float, float, float] = (400.0, 400.0, 400.0)  # 1/s^2, world x y z
    base_pos_kd: tuple[float, float, float] = (40.0, 40.0, 40.0)  # 1/s
    base_rot_kp: tuple[float, float, float] = (400.0, 400.0, 400.0)  # 1/s^2, world roll pitch yaw
    base_rot_kd: tuple[float, float, float] = (40.0, 40.0, 40.0)  # 1/s
    swing_kp: float = 900.0  # 1/s^2, swing foot position, world frame
    swing_kd: float = 60.0  # 1/s
    posture_kp: float = 100.0  # 1/s^2, joint angles towards the plan's q
    posture_kd: float = 20.0  # 1/s
    contact_drift_kd: float = 10.0  # 1/s, stance feet: J_c qdd + Jdot_c v = -kd v_foot


@dataclass(frozen=True)
class TaskWeights:
    """Weights of the weighted formulation (squared residuals; accelerations in m/s^2, rad/s^2).

    The hierarchy uses the same weights inside each of its two levels.
    """

    base_linear: float = 100.0
    base_angular: float = 100.0
    swing_foot: float = 100.0
    posture: float = 0.1  # low: with 3-DoF legs it only competes with the base and feet
    force: float = 1e-4  # per N^2, regularisation towards an equal share of the weight
    # stance no-acceleration as a cost, only where the hard problem is infeasible (qp.py)
    contact_relaxed: float = 1e4


@dataclass(frozen=True)
class DriveGains:
    """Joint drive gains sent with each command (ours; ANYmal-like low-impedance drives).

    The WBC torque is the main actuation; the PD only holds the integrated reference within a tick.
    """

    stance_kp: float = 40.0  # N*m/rad
    stance_kd: float = 1.5  # N*m*s/rad
    swing_kp: float = 80.0  # N*m/rad
    swing_kd: float = 2.5  # N*m*s/rad
    damping_kd: float = 4.0  # N*m*s/rad, safe damping mode (as the sim's own damping, drives.py)


@dataclass(frozen=True)
class WbcConfig:
    """Everything that defines the WBC; the defaults stand and sway both ANYmals.

    Attributes:
        robot: registry name (``vaeloco.shared.robots``).
        formulation: "weighted" (one QP) or "hierarchy" (tasks, then posture and forces in the
            tasks' null space: two QPs).
        friction_mu: friction-pyramid coefficient used by the QP [-] (below the sim's 0.8).
        min_normal_force_n / max_normal_force_n: bounds of each stance foot's normal force [N].
        torque_limit_nm: joint torque limit [N*m]; None = the robot's (40 B, 80 C; paper §VI).
        torque_margin_nm: the QP keeps torques this far inside the limit, so solver tolerance
            never pushes a torque past it.
        unload_ticks: a stance foot whose planned lift-off is this many ticks ahead (or fewer) has
            its maximum normal force ramped down linearly towards the minimum, so it leaves the
            ground unloaded.
        touchdown_min_air_s: the touchdown gate (``contact_gate``): a foot in planned swing that
            measures ground contact after at least this long off the ground is held as stance
            until its plan has it in stance; None turns the gate off.
        late_touchdown_height_m: a foot in planned stance, off the ground that long and more
            than this above the feet on the ground, is swing until it lands, reaching down at
            ``late_touchdown_speed_mps``.
        plan_timeout_s: a plan older than this (robot time) makes the WBC hold the stance.
        failure_hold_s: after a failed QP the last good solution is reused for this long, then
            the WBC goes to damping (latched until ``reset``).
        eps_abs: proxsuite absolute accuracy (contact and posture equalities hold to this).
        max_iter: proxsuite iteration cap (bounds the solve time of an infeasible problem).
    """

    robot: str = "anymal_b"
    formulation: str = "weighted"
    control_rate_hz: float = CONTROL_RATE_HZ
    friction_mu: float = 0.6
    min_normal_force_n: float = 5.0
    max_normal_force_n: float = 600.0
    torque_limit_nm: float | None = None
    torque_margin_nm: float = 1e-3
    unload_ticks: int = 20  # 50 ms at 400 Hz
    touchdown_min_air_s: float | None = 0.05  # None: planned stance only (contact_gate)
    late_touchdown_height_m: float = 0.005  # planned stance this far up is swing (contact_gate)
    late_touchdown_speed_mps: float = 1.0  # how fast such a foot reaches down to the ground
    plan_timeout_s: float = 0.020
    failure_hold_s: float = 0.050
    eps_abs: float = 1e-7
    max_iter: int = 200
    gains: TaskGains = field(default_factory=TaskGains)
    weights: TaskWeights = field(default_factory=TaskWeights)
    drives: DriveGains = field(default_factory=DriveGains)

    def __post_init__(self) -> None:
        if self.formulation not in FORMULATIONS:
            raise ValueError(f"formulation must be one of {FORMULATIONS}, got {self.formulation!r}")
        if self.friction_mu <= 0.0:
            raise ValueError(f"friction_mu must be > 0, got {self.friction_mu}")
        if not 0.0 <= self.min_normal_force_n <= self.max_normal_force_n:
            raise ValueError("need 0 <= min_normal_force_n <= max_normal_force_n")
        if self.torque_limit_nm is not None and self.torque_limit_nm < 0.0:
            raise ValueError(f"torque_limit_nm must be >= 0, got {self.torque_limit_nm}")
        if self.unload_ticks < 1:
            raise ValueError(f"unload_ticks must be >= 1, got {self.unload_ticks}")

    @property
    def dt_s(self) -> float:
        return 1.0 / self.control_rate_hz
