"""Pinocchio kinematics and dynamics of one robot state, on preallocated data (no allocation of
``pin.Data`` per tick).

Velocities and accelerations are in pinocchio's free-flyer convention: v[0:6] = base twist
(linear, angular) in the base frame (= ``RobotState.base_twist_base``), v[6:18] joint rates in
pinocchio's joint order. Foot quantities are the foot sphere centres, LOCAL_WORLD_ALIGNED (world
axes at the foot), legs in canonical order LF, RF, LH, RH.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from vaeloco.shared.robots import NUM_LEGS, Robot

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
NV = 18  # 6 base + 12 joints


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors (np.cross costs ~20 us on these sizes)."""
    return pin.skew(a) @ b


class WholeBodyModel:
    """M, h, foot Jacobians, Jdot*v and foot positions/velocities of the current state."""

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.model = robot.pin_model
        self.data = self.model.createData()
        self.foot_frame_ids = robot.foot_frame_ids
        self.q_pin = np.zeros(self.model.nq)
        self.v_pin = np.zeros(NV)
        self._zero_a = np.zeros(NV)
        self.mass_matrix = np.zeros((NV, NV))  # M(q)
        self._lower = np.tril_indices(NV, -1)
        self.nonlinear = np.zeros(NV)  # h(q, v) = C(q, v) v + g(q)
        self.foot_jacobian_world = np.zeros((NUM_LEGS, 3, NV))  # linear, LOCAL_WORLD_ALIGNED
        self.foot_bias_acc_world = np.zeros((NUM_LEGS, 3))  # Jdot v [m/s^2]
        self.foot_pos_world = np.zeros((NUM_LEGS, 3))  # m
        self.foot_vel_world = np.zeros((NUM_LEGS, 3))  # m/s
        self.rot_world_base = np.eye(3)

    def update(self, base_pos_world: np.ndarray, base_quat_wxyz: np.ndarray,
               base_twist_base: np.ndarray, q: np.ndarray, qd: np.ndarray) -> None:
        """Recompute every quantity for a state given in canonical order."""
        model, data = self.model, self.data
        self.q_pin[:] = self.robot.pin_configuration(base_pos_world, base_quat_wxyz, q)
        self.v_pin[0:6] = base_twist_base
        self.v_pin[self.robot.pin_v_idx] = qd
        # One pass: kinematics with a = 0 (so frame accelerations are the bias Jdot v), M, h, J.
        pin.computeAllTerms(model, data, self.q_pin, self.v_pin)
        pin.updateFramePlacements(model, data)
        self.mass_matrix[:] = data.M
        lower = self._lower  # pinocchio only guarantees the upper triangle: mirror it
        self.mass_matrix[lower] = self.mass_matrix.T[lower]
        self.nonlinear[:] = data.nle
        self.rot_world_base[:] = data.oMi[1].rotation
        for leg, frame_id in enumerate(self.foot_frame_ids):
            jac = pin.getFrameJacobian(model, data, frame_id, LWA)[0:3]
            self.foot_jacobian_world[leg] = jac
            self.foot_bias_acc_world[leg] = pin.getFrameClassicalAcceleration(
                model, data, frame_id, LWA).linear
            self.foot_pos_world[leg] = data.oMf[frame_id].translation
        self.foot_vel_world[:] = self.foot_jacobian_world @ self.v_pin


class PlanKinematics:
    """Forward kinematics of a planned whole-body trajectory (the "joints" swing reference)."""

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.model = robot.pin_model
        self.data = self.model.createData()
        self._v = np.zeros(NV)
        self._a = np.zeros(NV)

    def feet_world(self, base_pos_world: np.ndarray, base_quat_wxyz: np.ndarray,
                   base_twist_base: np.ndarray, q: np.ndarray, qd: np.ndarray,
                   base_acc_base: np.ndarray, qdd: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Foot positions [m], velocities [m/s] and accelerations [m/s^2] in world, (4, 3) each.

        ``base_acc_base`` is d/dt of ``base_twist_base`` (pinocchio's free-flyer acceleration).
        """
        model, data, robot = self.model, self.data, self.robot
        q_pin = robot.pin_configuration(base_pos_world, base_quat_wxyz, q)
        self._v[0:6] = base_twist_base
        self._v[robot.pin_v_idx] = qd
        self._a[0:6] = base_acc_base
        self._a[robot.pin_v_idx] = qdd
        pin.forwardKinematics(model, data, q_pin, self._v, self._a)
        pin.updateFramePlacements(model, data)
        pos = np.empty((NUM_LEGS, 3))
        vel = np.empty((NUM_LEGS, 3))
        acc = np.empty((NUM_LEGS, 3))
        for leg, frame_id in enumerate(robot.foot_frame_ids):
            pos[leg] = data.oMf[frame_id].translation
            vel[leg] = pin.getFrameVelocity(model, data, frame_id, LWA).linear
            acc[leg] = pin.getFrameClassicalAcceleration(model, data, frame_id, LWA).linear
        return pos, vel, acc
