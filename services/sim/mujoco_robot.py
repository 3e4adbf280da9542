"""MuJoCo ANYmal on flat ground: the simulated implementation of the robot interface."""

from __future__ import annotations

import math
from collections.abc import Iterator

import mujoco
import numpy as np

from vaeloco.services.sim.drives import DriveSetpoint, drive_torque
from vaeloco.shared.clock import TICK_S
from vaeloco.shared.geometry import quat_from_yaw, rotation_matrix_from_quat_wxyz
from vaeloco.shared.messages import RobotState
from vaeloco.shared.robots import (
    CanonicalState,
    canonical_to_mj,
    canonical_to_mj_ctrl,
    get_robot,
    mj_indices,
    mj_state_to_canonical,
)

CONTACT_FORCE_THRESHOLD_N = 1.0  # a foot counts as in contact above this normal force


class MujocoRobot:
    """An ANYmal in MuJoCo, stepped one control tick at a time with the drive law every substep."""

    def __init__(self, robot: str = "anymal_b", control_dt_s: float = TICK_S,
                 physics_dt_s: float = 0.0005, friction: float = 0.8, seed: int = 0,
                 init_joint_noise_rad: float = 0.0) -> None:
        self.robot = get_robot(robot)
        self.name = robot
        self.torque_limit_nm = self.robot.torque_limit_nm
        self.q_stand = np.asarray(self.robot.q_stand, dtype=float)
        self.substeps = round(control_dt_s / physics_dt_s)
        if self.substeps < 1 or not math.isclose(self.substeps * physics_dt_s, control_dt_s):
            raise ValueError(f"control tick {control_dt_s} s is not a whole number of "
                             f"physics steps of {physics_dt_s} s")
        self.control_dt_s = control_dt_s
        self.model = self.robot.make_mj_model(timestep_s=physics_dt_s, ground_friction=friction)
        self.data = mujoco.MjData(self.model)
        self.idx = mj_indices(self.model)
        self._rng = np.random.default_rng(seed)
        self._init_joint_noise_rad = init_joint_noise_rad
        self._time_offset_s = 0.0
        self._push_force_world = np.zeros(3)
        self._push_substeps_left = 0
        self._tau_applied = np.zeros(12)
        self.reset(0.0, 0.0, 0.0)

    # ------------------------------------------------------------------------------ interface
    @property
    def time_s(self) -> float:
        return self._time_offset_s + self.data.time

    def reset(self, x_m: float, y_m: float, yaw_rad: float) -> None:
        stand = self.robot.stand_state()
        time_s = self.time_s if hasattr(self, "data") else 0.0
        mujoco.mj_resetData(self.model, self.data)
        self._time_offset_s = time_s
        quat_wxyz = quat_from_yaw(yaw_rad)
        noise = self._rng.normal(0.0, self._init_joint_noise_rad, 12)
        state = CanonicalState(
            base_pos_world=np.array([x_m, y_m, stand.base_pos_world[2]]),
            base_quat_wxyz=quat_wxyz, base_twist_base=np.zeros(6), q=stand.q + noise,
            qd=np.zeros(12))
        canonical_to_mj(self.idx, state, self.data.qpos, self.data.qvel)
        self._push_substeps_left = 0
        self.data.xfrc_applied[:] = 0.0
        self._tau_applied = np.zeros(12)
        mujoco.mj_forward(self.model, self.data)

    def push(self, force_world: np.ndarray, duration_s: float) -> None:
        self._push_force_world = np.asarray(force_world, dtype=float).copy()
        self._push_substeps_left = max(1, round(duration_s / self.model.opt.timestep))

    def step(self, setpoint: DriveSetpoint) -> None:
        model, data, idx = self.model, self.data, self.idx
        for _ in range(self.substeps):
            q = data.qpos[idx.qpos_idx]
            qd = data.qvel[idx.dof_idx]
            self._tau_applied = drive_torque(setpoint, q, qd, self.torque_limit_nm)
            canonical_to_mj_ctrl(idx, self._tau_applied, data.ctrl)
            if self._push_substeps_left > 0:
                data.xfrc_applied[idx.base_body_id, :3] = self._push_force_world
                self._push_substeps_left -= 1
            else:
                data.xfrc_applied[idx.base_body_id, :3] = 0.0
            mujoco.mj_step(model, data)
        # Positions, contacts and contact forces consistent with the state just reached.
        mujoco.mj_forward(model, data)

    def measure(self, k: int, seq: int) -> RobotState:
        data, idx = self.data, self.idx
        state = mj_state_to_canonical(idx, data.qpos, data.qvel)
        rot_world_base = rotation_matrix_from_quat_wxyz(state.base_quat_wxyz)
        feet_world = data.site_xpos[idx.foot_site_ids]  # (4, 3)
        feet_base = (feet_world - state.base_pos_world) @ rot_world_base
        forces = self.foot_forces_world()
        return RobotState(
            k=k, t=self.time_s, seq=seq, base_pos_world=state.base_pos_world,
            base_quat_world=state.base_quat_wxyz, base_twist_base=state.base_twist_base,
            q=state.q, qd=state.qd, tau=self._tau_applied.copy(),
            foot_pos_base=feet_base.reshape(12), foot_force_world=forces.reshape(12),
            contact=(forces[:, 2] > CONTACT_FORCE_THRESHOLD_N).astype(float))

    # ------------------------------------------------------------------------------ sensing
    def _ground_contacts(self) -> Iterator[tuple[int, int]]:
        """(contact index, the robot geom touching the ground) of every ground contact."""
        data, ground = self.data, self.idx.ground_geom_id
        for i in range(data.ncon):
            g1, g2 = data.contact[i].geom1, data.contact[i].geom2
            if ground in (g1, g2):
                yield i, (g2 if g1 == ground else g1)

    def foot_forces_world(self) -> np.ndarray:
        """Ground reaction force on each foot (4, 3), N, world frame, summed over its contacts."""
        model, data, idx = self.model, self.data, self.idx
        forces = np.zeros((4, 3))
        wrench = np.zeros(6)
        for i, other in self._ground_contacts():
            legs = np.flatnonzero(idx.foot_geom_ids == other)
            if legs.size == 0:
                continue
            contact = data.contact[i]
            mujoco.mj_contactForce(model, data, i, wrench)
            # Contact frame rows are the axes; the force acts on geom2 along +normal.
            force_world = contact.frame.reshape(3, 3).T @ wrench[:3]
            forces[legs[0]] += force_world if other == contact.geom2 else -force_world
        return forces

    def non_foot_ground_contacts(self) -> list[str]:
        """Names of robot bodies other than the feet touching the ground (a fall, if not empty)."""
        model = self.model
        return [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, model.geom_bodyid[other])
                or str(other)
                for _, other in self._ground_contacts() if other not in self.idx.foot_geom_ids]

    def linear_momentum_world(self) -> np.ndarray:
        """Total linear momentum of the robot (3,), kg·m/s, world frame."""
        mujoco.mj_subtreeVel(self.model, self.data)
        base = self.idx.base_body_id
        return self.model.body_subtreemass[base] * self.data.subtree_linvel[base].copy()
