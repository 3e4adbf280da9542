"""Footholds: the neutral point of each coming step and the reach limit of its correction.

The neutral point (Raibert's rule, paper §IV-A / Dynamic Gaits) is where the foot's hip will be in
the middle of its coming stance if the base follows the commanded twist from its pose now: the
stance is then symmetric under the hip. "Hip" is the foot's nominal position in the base frame.
The inverted-pendulum (capture-point) correction for the measured motion is chosen by the base
planner (``base_motion``: a shift of the landing pair, optimised with the CoM motion from the
measured CoM state); here it is only clipped to the leg's reach, a box in the heading frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vaeloco.shared.geometry import rotation_2d


@dataclass(frozen=True)
class FootholdConfig:
    # Reach: a foothold stays within this box around its neutral point (heading x, y) [m] (ours).
    max_shift_m: tuple[float, float] = (0.20, 0.15)


def pose_after(base_xy_world: np.ndarray, yaw_rad: float, v_base: np.ndarray, wz_radps: float,
               t_s: float) -> tuple[np.ndarray, float]:
    """Base xy [m] and yaw [rad] after ``t_s`` at the constant twist (v_base: base-frame xy
    velocity [m/s], wz [rad/s]): an arc."""
    yaw_t = yaw_rad + wz_radps * t_s
    if abs(wz_radps) < 1e-9:
        return base_xy_world + rotation_2d(yaw_rad) @ v_base * t_s, yaw_t
    ds, dc = math.sin(yaw_t) - math.sin(yaw_rad), math.cos(yaw_t) - math.cos(yaw_rad)
    integral = np.array([[ds, dc], [-dc, ds]]) / wz_radps  # int_0^t R(yaw + wz tau) dtau
    return base_xy_world + integral @ v_base, yaw_t


def neutral_foothold_world(base_xy_world: np.ndarray, yaw_rad: float, v_cmd_base: np.ndarray,
                           wz_cmd_radps: float, hip_xy_base: np.ndarray,
                           mid_stance_in_s: float) -> np.ndarray:
    """Where the hip is at mid-stance (``mid_stance_in_s`` from now) under the commanded twist
    (v_cmd_base: base-frame xy velocity [m/s], wz [rad/s]) from the base pose now [m, rad]."""
    pos, yaw = pose_after(base_xy_world, yaw_rad, v_cmd_base, wz_cmd_radps, mid_stance_in_s)
    return pos + rotation_2d(yaw) @ hip_xy_base


def clip_shift(shift_world: np.ndarray, yaw_rad: float, config: FootholdConfig) -> np.ndarray:
    """A foothold correction [m] (world xy) clipped to the reach box in the heading frame."""
    rot = rotation_2d(yaw_rad)
    limit = np.asarray(config.max_shift_m)
    return rot @ np.clip(rot.T @ np.asarray(shift_world, dtype=float), -limit, limit)
