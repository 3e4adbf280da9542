"""The WBC's own fallback plan: hold the current stance (base pose, joints, feet) with all feet
in contact. Used while no fresh plan is available."""

from __future__ import annotations

import numpy as np

from vaeloco.shared.geometry import rotation_matrix_from_quat_wxyz
from vaeloco.shared.messages import Plan, RobotState


def hold_plan(state: RobotState) -> Plan:
    """A one-row stand plan built from ``state``: stay where you are, at rest, four feet down."""
    rot = rotation_matrix_from_quat_wxyz(state.base_quat_world)
    feet_world = state.base_pos_world + state.foot_pos_base.reshape(4, 3) @ rot.T
    return Plan(
        k=state.k, seq=0, source="stand", swing_reference="feet",
        base_pos_world=np.array([state.base_pos_world]),
        base_quat_world=np.array([state.base_quat_world]),
        base_twist_base=np.zeros((1, 6)),
        q=np.array([state.q]), qd=np.zeros((1, 12)),
        foot_pos_world=feet_world.reshape(1, 12), foot_vel_world=np.zeros((1, 12)),
        contact=np.ones((1, 4)))
