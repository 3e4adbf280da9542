"""The ``stand`` plan source: stand still, sway the base, or stand on three legs.

Time ``t`` is measured from the first state the planner sees (robot time, ticks at 400 Hz). At that
moment it captures the feet's world positions and the base pose. From there:

    settle   over ``settle_s`` the base moves smoothly to the target height, level, captured yaw;
    sway     lateral offset (in the captured heading frame) and yaw, A sin(2 pi f t), with the
             amplitude faded in over ``settle_s`` (default amplitudes 0);
    lift     if ``lift_leg`` is set: from ``lift_start_s`` the base shifts its centre of mass over
             the centroid of the three other feet (``support_shift_fraction`` of the way,
             over ``shift_duration_s``), then the foot rises
             ``lift_height_m`` (``rise_duration_s``) and stays up; with ``lift_hold_s`` set it is
             lowered again after that time and the base shifts back.

Stance feet stay at their captured positions. Joint angles come from inverse kinematics of the
feet given the planned base pose, joint rates from the foot and base velocities, so the plan is
consistent whether the WBC tracks its feet or its joints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from vaeloco.shared.clock import CONTROL_RATE_HZ, HORIZON_ROWS
from vaeloco.shared.geometry import quat_from_yaw, rotation_matrix_from_quat_wxyz, yaw_of
from vaeloco.shared.messages import GaitParams, Plan, RobotState
from vaeloco.shared.robots import LEGS, Robot

STAND_SAG_M = 0.005  # ours: the base sits a few mm below the nominal height on soft contacts
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class StandPlannerConfig:
    """What the stand planner does (lengths m, angles rad, times s since the planner started)."""

    base_height_m: float | None = None  # None: robot standing height minus STAND_SAG_M
    settle_s: float = 0.5
    sway_lateral_m: float = 0.0  # amplitude
    sway_yaw_rad: float = 0.0  # amplitude
    sway_frequency_hz: float = 0.5
    lift_leg: str | None = None  # None or one of LF, RF, LH, RH
    lift_height_m: float = 0.10
    lift_start_s: float = 1.0
    shift_duration_s: float = 1.5
    rise_duration_s: float = 1.0
    lift_hold_s: float | None = None  # None: keep the foot up
    # How far (0..1) the CoM moves from the middle of the four feet towards the centroid of the
    # three support feet; 1 over-stretches the far leg of ANYmal C (its knee straightens).
    support_shift_fraction: float = 0.6
    horizon: int = HORIZON_ROWS
    gait: GaitParams = field(default_factory=GaitParams)  # amplitude 0: standing

    def __post_init__(self) -> None:
        if self.lift_leg is not None and self.lift_leg not in LEGS:
            raise ValueError(f"lift_leg must be None or one of {LEGS}, got {self.lift_leg!r}")
        if self.horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {self.horizon}")
        for name in ("settle_s", "shift_duration_s", "rise_duration_s"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{name} must be > 0")


def smoothstep(x: float) -> tuple[float, float]:
    """Quintic 0 -> 1 on x in [0, 1] (zero rate and curvature at both ends) and its derivative."""
    if x <= 0.0:
        return 0.0, 0.0
    if x >= 1.0:
        return 1.0, 0.0
    return x**3 * (10 - 15 * x + 6 * x * x), 30 * x * x * (1 - x) ** 2


@dataclass(frozen=True)
class _Row:
    base_pos_world: np.ndarray
    base_quat_world: np.ndarray
    base_twist_base: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    foot_pos_world: np.ndarray  # (4, 3)
    foot_vel_world: np.ndarray  # (4, 3)
    contact: np.ndarray  # (4,)


class StandPlanner:
    """Plan source ``stand``: call :meth:`plan` once per tick with the latest state."""

    def __init__(self, config: StandPlannerConfig, robot: Robot) -> None:
        self.config = config
        self.robot = robot
        self.model = robot.pin_model
        self.data = self.model.createData()
        self.base_height_m = (robot.base_height_stand_m - STAND_SAG_M
                              if config.base_height_m is None else config.base_height_m)
        self.lift_index = None if config.lift_leg is None else LEGS.index(config.lift_leg)
        self._seq = 0
        self._k0: int | None = None
        self._rows: dict[int, _Row] = {}
        self._q_guess = robot.q_stand.copy()
        # Captured at start.
        self.feet_world0 = np.zeros((4, 3))
        self.base_pos_world0 = np.zeros(3)
        self.yaw0_rad = 0.0
        self._com_offset_base = np.zeros(3)

    # ------------------------------------------------------------------------------ API
    def plan(self, state: RobotState, gait: GaitParams | None = None) -> Plan:
        """The plan for ticks state.k .. state.k + horizon - 1. ``gait`` is ignored: the stand
        planner's motion is its configuration (it sends ``config.gait``, standing)."""
        if self._k0 is None:
            self._capture(state)
        for k in [k for k in self._rows if k < state.k]:
            del self._rows[k]
        rows = [self._row(k) for k in range(state.k, state.k + self.config.horizon)]
        plan = Plan(
            k=state.k, seq=self._seq, source="stand", swing_reference="feet",
            base_pos_world=np.array([r.base_pos_world for r in rows]),
            base_quat_world=np.array([r.base_quat_world for r in rows]),
            base_twist_base=np.array([r.base_twist_base for r in rows]),
            q=np.array([r.q for r in rows]), qd=np.array([r.qd for r in rows]),
            foot_pos_world=np.array([r.foot_pos_world.reshape(12) for r in rows]),
            foot_vel_world=np.array([r.foot_vel_world.reshape(12) for r in rows]),
            contact=np.array([r.contact for r in rows]), gait=self.config.gait)
        self._seq += 1
        return plan

    def reset(self) -> None:
        """Forget the captured stance (e.g. after a sim reset): the next state is captured anew."""
        self._k0 = None
        self._rows.clear()

    def time_s(self, k: int) -> float:
        """Planner time of tick ``k`` [s] (0 at the first state seen)."""
        return 0.0 if self._k0 is None else (k - self._k0) / CONTROL_RATE_HZ

    # ------------------------------------------------------------------------------ internals
    def _capture(self, state: RobotState) -> None:
        self._k0 = state.k
        rot = rotation_matrix_from_quat_wxyz(state.base_quat_world)
        self.feet_world0 = state.base_pos_world + state.foot_pos_base.reshape(4, 3) @ rot.T
        self.base_pos_world0 = np.array(state.base_pos_world, dtype=float)
        self.yaw0_rad = yaw_of(rot)
        self._q_guess = np.array(state.q, dtype=float)
        q_pin = self.robot.pin_configuration(np.zeros(3), np.array([1.0, 0, 0, 0]),
                                             self.robot.q_stand)
        self._com_offset_base = pin.centerOfMass(self.model, self.data, q_pin)

    def _support_shift_world(self) -> np.ndarray:
        """Base xy offset moving the CoM towards the centroid of the three support feet."""
        support = [leg for leg in range(4) if leg != self.lift_index]
        centroid = self.feet_world0[support, 0:2].mean(axis=0)
        c, s = math.cos(self.yaw0_rad), math.sin(self.yaw0_rad)
        com_offset_world = np.array([[c, -s], [s, c]]) @ self._com_offset_base[0:2]
        full = centroid - (self.base_pos_world0[0:2] + com_offset_world)
        return self.config.support_shift_fraction * full

    def _lift_profile(self, t: float) -> tuple[float, float, float, float, bool]:
        """(shift fraction, its rate, foot rise [m], rise rate [m/s], lifted foot in contact)."""
        cfg = self.config
        if self.lift_index is None:
            return 0.0, 0.0, 0.0, 0.0, True
        t_shift = cfg.lift_start_s
        t_rise = t_shift + cfg.shift_duration_s
        t_up = t_rise + cfg.rise_duration_s
        shift, shift_rate = smoothstep((t - t_shift) / cfg.shift_duration_s)
        rise, rise_rate = smoothstep((t - t_rise) / cfg.rise_duration_s)
        in_contact = t < t_rise
        if cfg.lift_hold_s is not None:
            t_lower = t_up + cfg.lift_hold_s
            t_down = t_lower + cfg.rise_duration_s
            if t >= t_lower:
                lower, lower_rate = smoothstep((t - t_lower) / cfg.rise_duration_s)
                rise, rise_rate = 1.0 - lower, -lower_rate
                in_contact = t >= t_down
                back, back_rate = smoothstep((t - t_down) / cfg.shift_duration_s)
                shift, shift_rate = 1.0 - back, -back_rate
        return (shift, shift_rate / cfg.shift_duration_s, cfg.lift_height_m * rise,
                cfg.lift_height_m * rise_rate / cfg.rise_duration_s, in_contact)

    def _row(self, k: int) -> _Row:
        row = self._rows.get(k)
        if row is None:
            row = self._compute_row(self.time_s(k))
            self._rows[k] = row
        return row

    def _compute_row(self, t: float) -> _Row:
        cfg = self.config
        # Base pose: settle from the captured pose, then sway and shift.
        settle, settle_rate = smoothstep(t / cfg.settle_s)
        settle_rate /= cfg.settle_s
        target0 = np.array([*self.base_pos_world0[0:2], self.base_height_m])
        pos = self.base_pos_world0 + settle * (target0 - self.base_pos_world0)
        vel = settle_rate * (target0 - self.base_pos_world0)

        omega = 2 * math.pi * cfg.sway_frequency_hz
        wave, wave_rate = math.sin(omega * t), omega * math.cos(omega * t)
        env, env_rate = settle, settle_rate  # amplitude faded in while settling
        lateral = cfg.sway_lateral_m * env * wave
        lateral_rate = cfg.sway_lateral_m * (env_rate * wave + env * wave_rate)
        yaw = self.yaw0_rad + cfg.sway_yaw_rad * env * wave
        yaw_rate = cfg.sway_yaw_rad * (env_rate * wave + env * wave_rate)
        left = np.array([-math.sin(self.yaw0_rad), math.cos(self.yaw0_rad), 0.0])
        pos = pos + lateral * left
        vel = vel + lateral_rate * left

        shift, shift_rate, rise, rise_rate, lifted_in_contact = self._lift_profile(t)
        if self.lift_index is not None:
            offset = np.array([*self._support_shift_world(), 0.0])
            pos = pos + shift * offset
            vel = vel + shift_rate * offset

        quat = quat_from_yaw(yaw)
        rot = rotation_matrix_from_quat_wxyz(quat)
        twist = np.concatenate([rot.T @ vel, rot.T @ np.array([0.0, 0.0, yaw_rate])])

        feet = self.feet_world0.copy()
        feet_vel = np.zeros((4, 3))
        contact = np.ones(4)
        if self.lift_index is not None:
            feet[self.lift_index, 2] += rise
            feet_vel[self.lift_index, 2] = rise_rate
            contact[self.lift_index] = 1.0 if lifted_in_contact else 0.0

        q, qd = self._inverse_kinematics(pos, quat, twist, feet, feet_vel)
        return _Row(pos, quat, twist, q, qd, feet, feet_vel, contact)

    def _inverse_kinematics(self, pos: np.ndarray, quat: np.ndarray, twist: np.ndarray,
                            feet: np.ndarray, feet_vel: np.ndarray
                            ) -> tuple[np.ndarray, np.ndarray]:
        """Joint angles putting the feet at ``feet`` (world) for the base pose, and joint rates.

        Newton steps on each leg's 3x3 foot Jacobian, started from the previous row's solution.
        """
        robot, model, data = self.robot, self.model, self.data
        q = self._q_guess.copy()
        for _ in range(20):
            q_pin = robot.pin_configuration(pos, quat, q)
            pin.computeJointJacobians(model, data, q_pin)
            pin.updateFramePlacements(model, data)
            err = feet - np.array([data.oMf[f].translation for f in robot.foot_frame_ids])
            if np.abs(err).max() < 1e-9:
                break
            for leg, frame_id in enumerate(robot.foot_frame_ids):
                cols = robot.pin_v_idx[3 * leg:3 * leg + 3]
                jac = pin.getFrameJacobian(model, data, frame_id, LWA)[0:3, cols]
                q[3 * leg:3 * leg + 3] += np.linalg.solve(jac, err[leg])
        # Joint rates: J_leg qd_leg = v_foot - J_base v_base (with the final configuration).
        qd = np.zeros(12)
        q_pin = robot.pin_configuration(pos, quat, q)
        pin.computeJointJacobians(model, data, q_pin)
        for leg, frame_id in enumerate(robot.foot_frame_ids):
            jac = pin.getFrameJacobian(model, data, frame_id, LWA)[0:3]
            cols = robot.pin_v_idx[3 * leg:3 * leg + 3]
            qd[3 * leg:3 * leg + 3] = np.linalg.solve(jac[:, cols],
                                                      feet_vel[leg] - jac[:, 0:6] @ twist)
        self._q_guess = q
        return q, qd
