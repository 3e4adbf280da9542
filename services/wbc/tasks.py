"""Acceleration-level task references (PD + feed-forward), in pinocchio's free-flyer convention.

Each function returns what the QP asks of the generalised acceleration qdd (nv = 18):
    base     qdd[0:6]      = desired base acceleration (d/dt of the base-frame twist)
    swing    J_f qdd       = desired foot acceleration (world) - Jdot_f v
    posture  qdd[6:18]     = desired joint accelerations
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from vaeloco.services.wbc.config import TaskGains
from vaeloco.services.wbc.model import WholeBodyModel, cross3
from vaeloco.services.wbc.reference import TickReference


def base_acceleration_des(model: WholeBodyModel, ref: TickReference,
                          gains: TaskGains) -> np.ndarray:
    """Desired d/dt (base twist in base frame) (6,) from world-frame PD + feed-forward.

    Linear: p_dd = a_ff + kp (p_ref - p) + kd (p_d_ref - p_d), then v_lin_dot = R^T p_dd - w x v.
    Angular: w_dot_world = a_ff + kp log3(R_ref R^T) + kd (w_ref - w), then w_dot_base = R^T ...
    """
    rot = model.rot_world_base
    v_lin_base = model.v_pin[0:3]
    w_base = model.v_pin[3:6]
    pos_world = model.q_pin[0:3]
    vel_world = rot @ v_lin_base
    w_world = rot @ w_base
    acc_world = (ref.base_lin_acc_world
                 + np.multiply(gains.base_pos_kp, ref.base_pos_world - pos_world)
                 + np.multiply(gains.base_pos_kd, ref.base_lin_vel_world - vel_world))
    rot_error_world = pin.log3(ref.rot_world_base @ rot.T)
    ang_acc_world = (ref.base_ang_acc_world
                     + np.multiply(gains.base_rot_kp, rot_error_world)
                     + np.multiply(gains.base_rot_kd, ref.base_ang_vel_world - w_world))
    out = np.empty(6)
    out[0:3] = rot.T @ acc_world - cross3(w_base, v_lin_base)
    out[3:6] = rot.T @ ang_acc_world
    return out


def swing_foot_acceleration_des(model: WholeBodyModel, ref: TickReference, leg: int,
                                gains: TaskGains) -> np.ndarray:
    """Desired world acceleration of one swing foot minus Jdot v, i.e. the target of J_f qdd."""
    acc = (ref.foot_acc_world[leg]
           + gains.swing_kp * (ref.foot_pos_world[leg] - model.foot_pos_world[leg])
           + gains.swing_kd * (ref.foot_vel_world[leg] - model.foot_vel_world[leg]))
    return acc - model.foot_bias_acc_world[leg]


def posture_acceleration_des(q: np.ndarray, qd: np.ndarray, ref: TickReference,
                             gains: TaskGains) -> np.ndarray:
    """Desired joint accelerations (12,), canonical order, towards the plan's joint trajectory."""
    return ref.qdd + gains.posture_kp * (ref.q - q) + gains.posture_kd * (ref.qd - qd)
