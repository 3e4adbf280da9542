"""The references of one tick, read from a Plan: row ``k - plan.k`` (clamped to the horizon),
with feed-forward accelerations finite-differenced over the horizon at 400 Hz.

Everything a task needs is in world frame except the joint quantities (canonical order).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vaeloco.services.wbc.model import PlanKinematics
from vaeloco.shared.geometry import rotation_matrix_from_one_quat_wxyz
from vaeloco.shared.messages import Plan

NEVER = 1 << 30  # "no lift-off within the horizon"


@dataclass(frozen=True)
class TickReference:
    """References for one control tick (world frame unless named otherwise)."""

    row: int  # plan row used
    base_pos_world: np.ndarray  # (3,) m
    rot_world_base: np.ndarray  # (3, 3)
    base_lin_vel_world: np.ndarray  # (3,) m/s
    base_ang_vel_world: np.ndarray  # (3,) rad/s
    base_lin_acc_world: np.ndarray  # (3,) m/s^2, feed-forward
    base_ang_acc_world: np.ndarray  # (3,) rad/s^2, feed-forward
    q: np.ndarray  # (12,) rad
    qd: np.ndarray  # (12,) rad/s
    qdd: np.ndarray  # (12,) rad/s^2, feed-forward
    foot_pos_world: np.ndarray  # (4, 3) m
    foot_vel_world: np.ndarray  # (4, 3) m/s
    foot_acc_world: np.ndarray  # (4, 3) m/s^2, feed-forward
    stance: np.ndarray  # (4,) bool, planned stance
    ticks_to_liftoff: np.ndarray  # (4,) int, rows until a stance foot's planned swing (or NEVER)


def _difference_rows(plan_len: int, row: int) -> tuple[int, int]:
    """Rows (a, b) whose difference, divided by (b - a) ticks, estimates the rate at ``row``."""
    if plan_len < 2:
        return row, row
    return max(row - 1, 0), min(row + 1, plan_len - 1)


def _rate(values: np.ndarray, a: int, b: int, rate_hz: float) -> np.ndarray:
    if a == b:
        return np.zeros(values.shape[1:])
    return (values[b] - values[a]) * (rate_hz / (b - a))


def _world_twist(plan: Plan, row: int) -> tuple[np.ndarray, np.ndarray]:
    rot = rotation_matrix_from_one_quat_wxyz(plan.base_quat_world[row])
    twist = plan.base_twist_base[row]
    return rot @ twist[0:3], rot @ twist[3:6]


def sample_plan(plan: Plan, k: int, rate_hz: float,
                kinematics: PlanKinematics | None = None) -> TickReference:
    """The references of tick ``k`` (``kinematics``: needed for a "joints" swing reference)."""
    horizon = plan.base_pos_world.shape[0]
    row = min(max(k - plan.k, 0), horizon - 1)
    a, b = _difference_rows(horizon, row)
    rot = rotation_matrix_from_one_quat_wxyz(plan.base_quat_world[row])
    lin_vel, ang_vel = _world_twist(plan, row)
    if a == b:
        lin_acc = np.zeros(3)
        ang_acc = np.zeros(3)
    else:
        lin_a, ang_a = _world_twist(plan, a)
        lin_b, ang_b = _world_twist(plan, b)
        scale = rate_hz / (b - a)
        lin_acc = (lin_b - lin_a) * scale
        ang_acc = (ang_b - ang_a) * scale
    qdd = _rate(plan.qd, a, b, rate_hz)

    if plan.swing_reference == "joints":
        if kinematics is None:
            raise ValueError("a 'joints' swing reference needs PlanKinematics")
        base_acc_base = _rate(plan.base_twist_base, a, b, rate_hz)
        foot_pos, foot_vel, foot_acc = kinematics.feet_world(
            plan.base_pos_world[row], plan.base_quat_world[row], plan.base_twist_base[row],
            plan.q[row], plan.qd[row], base_acc_base, qdd)
    else:
        foot_pos = plan.foot_pos_world[row].reshape(4, 3)
        foot_vel = plan.foot_vel_world[row].reshape(4, 3)
        foot_acc = _rate(plan.foot_vel_world, a, b, rate_hz).reshape(4, 3)

    contact = plan.contact[row:] > 0.5
    stance = contact[0]
    swing = ~contact
    ticks_to_liftoff = np.where(stance & swing.any(axis=0), swing.argmax(axis=0), NEVER)

    return TickReference(
        row=row, base_pos_world=plan.base_pos_world[row], rot_world_base=rot,
        base_lin_vel_world=lin_vel, base_ang_vel_world=ang_vel, base_lin_acc_world=lin_acc,
        base_ang_acc_world=ang_acc, q=plan.q[row], qd=plan.qd[row], qdd=qdd,
        foot_pos_world=foot_pos, foot_vel_world=foot_vel, foot_acc_world=foot_acc,
        stance=stance.copy(), ticks_to_liftoff=ticks_to_liftoff)
