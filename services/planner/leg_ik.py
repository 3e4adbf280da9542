"""Batched kinematics of the four legs in the base frame: foot positions, Jacobians, inverse.

Each leg is a chain base -> HAA -> HFE -> KFE -> foot sphere centre read from the pinocchio model
(joint placements, local joint axes and the ``<leg>_FOOT_CENTER`` frame), so ANYmal B and C (whose
joint frames are rotated differently) share one implementation. Everything is vectorised over
rows (time samples): one call solves the whole plan horizon. Legs and joints are in canonical
order; positions in metres, angles in radians.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from vaeloco.shared.robots import JOINTS_PER_LEG, LEGS, NUM_LEGS, Robot


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a x b over the last axis (np.cross is 3x slower on these small batches)."""
    ax, ay, az = a[..., 0], a[..., 1], a[..., 2]
    bx, by, bz = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx], axis=-1)


def _skew(axis: np.ndarray) -> np.ndarray:
    x, y, z = axis
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


class LegKinematics:
    """Forward and inverse kinematics of the feet in the base frame, for many rows at once."""

    def __init__(self, robot: Robot) -> None:
        model = robot.pin_model
        data = model.createData()
        q0 = pin.neutral(model)
        pin.forwardKinematics(model, data, q0)
        # Per joint (HAA, HFE, KFE): placement in the parent joint frame and the local axis,
        # stacked over legs: rot (3, 4, 3, 3), trans (3, 4, 3), skew of the axis (3, 4, 3, 3).
        rot = np.zeros((3, NUM_LEGS, 3, 3))
        trans = np.zeros((3, NUM_LEGS, 3))
        axes = np.zeros((3, NUM_LEGS, 3))
        for leg_i, leg in enumerate(LEGS):
            parent = model.getJointId("root_joint")
            for j, joint in enumerate(JOINTS_PER_LEG):
                jid = model.getJointId(f"{leg}_{joint}")
                if model.parents[jid] != parent:
                    raise ValueError(f"{leg}_{joint} is not a child of the previous leg joint")
                placement = model.jointPlacements[jid]
                rot[j, leg_i] = placement.rotation
                trans[j, leg_i] = placement.translation
                axes[j, leg_i] = self._local_axis(model, data, q0, jid)
                parent = jid
            frame = model.frames[robot.foot_frame_ids[leg_i]]
            if frame.parentJoint != parent:
                raise ValueError(f"foot frame of {leg} is not attached to {leg}_KFE")
        self._rot = rot
        self._trans = trans
        self._axes = axes
        self._k = np.array([[_skew(axes[j, leg]) for leg in range(NUM_LEGS)] for j in range(3)])
        self._k2 = self._k @ self._k
        self._eye = np.eye(3)
        self._foot_offset = np.array([model.frames[fid].placement.translation
                                      for fid in robot.foot_frame_ids])  # (4, 3) in KFE frame

    @staticmethod
    def _local_axis(model: pin.Model, data: pin.Data, q0: np.ndarray, jid: int) -> np.ndarray:
        """Rotation axis of a revolute joint in its own frame (from a small test rotation)."""
        rot0 = data.oMi[jid].rotation.copy()
        q = q0.copy()
        q[model.idx_qs[jid]] = 0.1
        pin.forwardKinematics(model, data, q)
        axis = pin.log3(rot0.T @ data.oMi[jid].rotation) / 0.1
        pin.forwardKinematics(model, data, q0)
        return axis / np.linalg.norm(axis)

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Feet (N, 4, 3) in base frame and their Jacobians (N, 4, 3, 3) w.r.t. each leg's joints.

        Args:
            q: (N, 12) joint angles, canonical order.
        """
        angles = np.asarray(q, dtype=float).reshape(-1, NUM_LEGS, 3)
        s = np.sin(angles)[..., None, None]
        c = 1.0 - np.cos(angles)[..., None, None]
        # Base -> HAA placement is constant: start from it.
        rot = None
        pos = np.zeros(angles.shape) + self._trans[0]
        origins, axes_base = [], []
        for j in range(3):
            rot_joint = self._eye + s[:, :, j] * self._k[j] + c[:, :, j] * self._k2[j]
            if rot is None:
                rot = self._rot[0] @ rot_joint
            else:
                pos = pos + (rot @ self._trans[j][:, :, None])[..., 0]
                rot = rot @ self._rot[j] @ rot_joint
            origins.append(pos)
            axes_base.append((rot @ self._axes[j][:, :, None])[..., 0])
        feet = pos + (rot @ self._foot_offset[:, :, None])[..., 0]
        jac = np.stack([_cross(axes_base[j], feet - origins[j]) for j in range(3)], axis=-1)
        return feet, jac

    def inverse(self, feet_base: np.ndarray, q_guess: np.ndarray, tol_m: float = 1e-5,
                max_iterations: int = 20,
                quadratic_m: float = 0.0) -> tuple[np.ndarray, np.ndarray, float]:
        """Joint angles (N, 12) putting the feet at ``feet_base`` (N, 4, 3) by Newton from a guess,
        the feet Jacobians (N, 4, 3, 3) of the last iterate and the largest foot error [m] there.

        The guess (N, 12) picks the branch (knee direction). Steps are damped and clipped to
        0.3 rad, so a foot out of reach leaves its leg stretched towards it instead of diverging.
        Iterations stop when the feet are within ``tol_m``, or after a step from within
        ``quadratic_m`` (Newton's error is then about its square) or below 1e-4 rad; the
        returned Jacobians and error are those of the angles before that last step.
        """
        target = np.asarray(feet_base, dtype=float).reshape(-1, NUM_LEGS, 3)
        q = np.array(q_guess, dtype=float).reshape(target.shape[0], NUM_LEGS, 3)
        for _ in range(max_iterations):
            feet, jac = self.forward(q.reshape(-1, 12))
            err = target - feet
            error_m = float(np.abs(err).max())
            if error_m < tol_m:
                break
            jt = np.swapaxes(jac, -1, -2)
            step = np.linalg.solve(jt @ jac + 1e-6 * self._eye, jt @ err[..., None])[..., 0]
            step = np.clip(step, -0.3, 0.3)
            q = q + step
            if error_m < quadratic_m or np.abs(step).max() < 1e-4:
                break
        return q.reshape(-1, 12), jac, error_m

    def joint_rates(self, jac: np.ndarray, feet_vel_base: np.ndarray) -> np.ndarray:
        """Joint rates (N, 12) giving the feet velocities ``feet_vel_base`` (N, 4, 3) relative to
        the base (base frame), with the Jacobians ``jac`` (N, 4, 3, 3) of :meth:`forward`."""
        vel = np.asarray(feet_vel_base, dtype=float).reshape(jac.shape[0], NUM_LEGS, 3, 1)
        jt = np.swapaxes(jac, -1, -2)  # damped: bounded rates for a stretched leg
        return np.linalg.solve(jt @ jac + 1e-8 * self._eye, jt @ vel)[..., 0].reshape(-1, 12)
