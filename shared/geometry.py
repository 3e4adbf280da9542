"""Rotations, yaw, angle wrapping and foot frames: the one place for them.

Quaternions are (w, x, y, z); a rotation matrix ``R_world_base`` maps base-frame vectors to the
world frame (columns are the base axes in world). Euler angles are ZYX (yaw, then pitch, then
roll). Angles are wrapped to (-pi, pi]: +pi stays +pi and -pi becomes +pi.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin


def rotation_matrix_from_quat_wxyz(quat_wxyz: np.ndarray) -> np.ndarray:
    """Rotation matrix R_world_base (3, 3) of a quaternion (w, x, y, z), normalised first; for
    an array (..., 4) of quaternions, the matrices (..., 3, 3)."""
    quat = np.asarray(quat_wxyz, dtype=float)
    w, x, y, z = np.moveaxis(quat / np.linalg.norm(quat, axis=-1, keepdims=True), -1, 0)
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def rotation_matrix_from_one_quat_wxyz(quat_wxyz: np.ndarray) -> np.ndarray:
    """R_world_base (3, 3) of one quaternion w x y z (normalised first); 3x faster than
    :func:`rotation_matrix_from_quat_wxyz` for a single one (the WBC's per-tick path)."""
    w, x, y, z = quat_wxyz
    return pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()


def quat_from_yaw(yaw_rad: float) -> np.ndarray:
    """The quaternion (w, x, y, z) of a rotation by ``yaw_rad`` about world z."""
    return np.array([math.cos(yaw_rad / 2), 0.0, 0.0, math.sin(yaw_rad / 2)])


def yaw_of(rot_world_base: np.ndarray) -> float:
    """Heading [rad] of a rotation matrix: the angle of the base x axis in the world xy plane."""
    return math.atan2(rot_world_base[1, 0], rot_world_base[0, 0])


def roll_pitch_yaw(quat_wxyz: np.ndarray) -> np.ndarray:
    """ZYX Euler angles (roll, pitch, yaw) [rad] of (..., 4) quaternions w x y z -> (..., 3)."""
    q = np.asarray(quat_wxyz, dtype=float)
    q = q / np.sqrt((q * q).sum(axis=-1, keepdims=True))
    w, x, y, z = np.moveaxis(q, -1, 0)
    rpy = np.empty(q.shape[:-1] + (3,))
    rpy[..., 0] = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    # (minimum/maximum: np.clip's overhead is most of a call on one quaternion)
    rpy[..., 1] = np.arcsin(np.minimum(1.0, np.maximum(-1.0, 2.0 * (w * y - z * x))))
    rpy[..., 2] = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return rpy


def quat_from_roll_pitch_yaw(roll: np.ndarray, pitch: np.ndarray,
                             yaw: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions w x y z from ZYX Euler angles [rad]; inverse of roll_pitch_yaw."""
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return np.stack([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy], axis=-1)


def wrap_angle(angle_rad: np.ndarray | float) -> np.ndarray | float:
    """An angle (or an array of them) [rad] wrapped to (-pi, pi]: +pi stays +pi, -pi becomes
    +pi (the range of atan2)."""
    return np.pi - np.mod(np.pi - angle_rad, 2.0 * np.pi)


def rotation_2d(yaw_rad: float) -> np.ndarray:
    """The (2, 2) rotation of the xy plane by ``yaw_rad`` (heading frame -> world)."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([[c, -s], [s, c]])


def feet_world(base_pos_world: np.ndarray, base_quat_world: np.ndarray,
               foot_pos_base: np.ndarray) -> np.ndarray:
    """(T, 4, 3) foot positions in world from the base poses (T, 3), (T, 4 wxyz) and the feet
    in the base frame (T, 12) or (T, 4, 3)."""
    rotation = rotation_matrix_from_quat_wxyz(base_quat_world)  # (T, 3, 3) R_world_base
    feet_base = np.asarray(foot_pos_base, dtype=float).reshape(len(rotation), -1, 3)
    return np.asarray(base_pos_world, dtype=float)[:, None, :] + np.einsum(
        "tij,tfj->tfi", rotation, feet_base)
