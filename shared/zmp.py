"""Zero-moment point (ZMP) of a motion and its signed distance to the support line.

The paper's feasibility measure (Sec. V-F): during two-foot stance (one diagonal pair in
contact) a dynamically consistent motion has its ZMP on the line between the two feet; the signed
distance of the ZMP to that line is compared between the VAE's plans and the expert dataset.

Three sources of a ZMP, all on flat ground at height ``ground_z_m`` (world z up):

    centroidal   from the centre of mass c and the centroidal angular momentum L (about c):
                 p = c_xy - (c_z - z0) / (a_z + g) a_xy + (-Ldot_y, Ldot_x) / (m (a_z + g)),
                 with a the CoM acceleration. ``zmp_from_trajectory`` takes a planned or a
                 recorded trajectory (base pose and twist, joints at a fixed rate), evaluates c,
                 m v_c and L with pinocchio and differentiates them.
    cop          the centre of pressure of the measured contact forces (the executed ZMP):
                 sum f_z,i p_i / sum f_z,i over the feet.
    lipm         a planner's own ZMP (e.g. ``services.planner.base_motion``), already a point.

Sign of the distance: positive on the side of the line the base's forward axis points to.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from vaeloco.shared.robots import Robot

GRAVITY_MPS2 = 9.81
DIAGONAL_PAIRS = ((0, 3), (1, 2))  # (LF, RH), (RF, LH), canonical leg indices


def zmp_from_centroidal(com_pos_world: np.ndarray, com_acc_world: np.ndarray, mass_kg: float,
                        ang_momentum_rate_world: np.ndarray | None = None,
                        ground_z_m: float = 0.0) -> np.ndarray:
    """ZMP (T, 2) [m] from CoM position (T, 3) [m], CoM acceleration (T, 3) [m/s^2] and,
    optionally, the rate of the centroidal angular momentum (T, 3) [N m] (world frame)."""
    c = np.atleast_2d(np.asarray(com_pos_world, dtype=float))
    a = np.atleast_2d(np.asarray(com_acc_world, dtype=float))
    vertical = a[:, 2] + GRAVITY_MPS2
    height = c[:, 2] - ground_z_m
    zmp = c[:, 0:2] - (height / vertical)[:, None] * a[:, 0:2]
    if ang_momentum_rate_world is not None:
        ldot = np.atleast_2d(np.asarray(ang_momentum_rate_world, dtype=float))
        zmp += np.column_stack([-ldot[:, 1], ldot[:, 0]]) / (mass_kg * vertical)[:, None]
    return zmp


def center_of_pressure(foot_pos_world: np.ndarray, foot_force_world: np.ndarray,
                       min_total_force_n: float = 1.0) -> np.ndarray:
    """CoP (T, 2) [m] of the feet's ground reactions: foot positions (T, 4, 3) or (T, 12) [m],
    forces (T, 4, 3) or (T, 12) [N]; NaN where the total normal force is below the minimum."""
    pos = np.asarray(foot_pos_world, dtype=float).reshape(-1, 4, 3)
    force = np.asarray(foot_force_world, dtype=float).reshape(-1, 4, 3)
    fz = np.clip(force[:, :, 2], 0.0, None)
    total = fz.sum(axis=1)
    cop = np.einsum("tl,tli->ti", fz, pos[:, :, 0:2]) / np.maximum(total, 1e-12)[:, None]
    cop[total < min_total_force_n] = np.nan
    return cop


def signed_distance_to_line(point_xy: np.ndarray, a_xy: np.ndarray, b_xy: np.ndarray,
                            forward_xy: np.ndarray) -> np.ndarray:
    """Signed distance (T,) [m] of points (T, 2) to the lines through a and b (T, 2); positive
    on the side ``forward_xy`` (T, 2) points to."""
    p, a, b = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (point_xy, a_xy, b_xy))
    forward = np.atleast_2d(np.asarray(forward_xy, dtype=float))
    direction = b - a
    normal = np.column_stack([-direction[:, 1], direction[:, 0]])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    flip = np.sign(np.einsum("ti,ti->t", normal, forward))
    normal *= np.where(flip == 0.0, 1.0, flip)[:, None]
    return np.einsum("ti,ti->t", p - a, normal)


def two_foot_pair(contact: np.ndarray) -> np.ndarray:
    """(T,) index into DIAGONAL_PAIRS of the pair in contact when exactly one diagonal pair is
    (the other two feet in the air), else -1."""
    c = np.asarray(contact, dtype=float).reshape(-1, 4) > 0.5
    out = np.full(len(c), -1)
    for i, (f, h) in enumerate(DIAGONAL_PAIRS):
        others = [leg for leg in range(4) if leg not in (f, h)]
        out[c[:, f] & c[:, h] & ~c[:, others].any(axis=1)] = i
    return out


def support_line_distances(zmp_xy: np.ndarray, feet_world: np.ndarray, contact: np.ndarray,
                           base_quat_world: np.ndarray) -> np.ndarray:
    """Signed distance (T,) [m] of the ZMP to the support line in two-foot stance, NaN elsewhere.

    Args:
        zmp_xy: (T, 2) ZMP [m].
        feet_world: (T, 4, 3) or (T, 12) foot positions [m] (the line joins the stance pair).
        contact: (T, 4) which feet are in contact (planned or measured).
        base_quat_world: (T, 4) base orientation w x y z (its forward axis gives the sign).
    """
    feet = np.asarray(feet_world, dtype=float).reshape(-1, 4, 3)
    quat = np.asarray(base_quat_world, dtype=float).reshape(-1, 4)
    w, x, y, z = quat.T
    forward = np.column_stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z)])
    pair = two_foot_pair(contact)
    out = np.full(len(feet), np.nan)
    for i, (f, h) in enumerate(DIAGONAL_PAIRS):
        rows = pair == i
        if rows.any():
            out[rows] = signed_distance_to_line(zmp_xy[rows], feet[rows, f, 0:2],
                                                feet[rows, h, 0:2], forward[rows])
    return out


def zmp_from_trajectory(robot: Robot, base_pos_world: np.ndarray, base_quat_world: np.ndarray,
                        base_twist_base: np.ndarray, q: np.ndarray, qd: np.ndarray,
                        rate_hz: float, include_angular_momentum: bool = True,
                        ground_z_m: float = 0.0) -> np.ndarray:
    """Centroidal ZMP (T, 2) [m] of a whole-body trajectory sampled at ``rate_hz``: rows of base
    pose (T, 3) / (T, 4 w x y z), base twist in the base frame (T, 6), joints q, qd (T, 12)
    (a Plan's rows, or a recorded RobotState stream). Momenta are differentiated by central
    differences, so the first and last rows use one-sided ones."""
    model = robot.pin_model
    data = model.createData()
    rows = len(base_pos_world)
    com = np.empty((rows, 3))
    lin_momentum = np.empty((rows, 3))
    ang_momentum = np.empty((rows, 3))
    for i in range(rows):
        q_pin = robot.pin_configuration(base_pos_world[i], base_quat_world[i], q[i])
        v_pin = robot.pin_velocity(base_twist_base[i], qd[i])
        momentum = pin.computeCentroidalMomentum(model, data, q_pin, v_pin)
        com[i] = data.com[0]
        lin_momentum[i] = momentum.linear
        ang_momentum[i] = momentum.angular
    if rows < 2:
        return com[:, 0:2].copy()
    dt = 1.0 / rate_hz
    com_acc = np.gradient(lin_momentum, dt, axis=0) / robot.mass_kg
    ldot = np.gradient(ang_momentum, dt, axis=0) if include_angular_momentum else None
    return zmp_from_centroidal(com, com_acc, robot.mass_kg, ldot, ground_z_m)
