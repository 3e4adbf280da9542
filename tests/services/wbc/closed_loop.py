"""Lockstep closed loop in one process: SimCore -> StandPlanner -> WbcCore -> SimCore."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from vaeloco.services.planner.stand import StandPlanner, StandPlannerConfig
from vaeloco.services.sim.core import SimConfig, SimCore
from vaeloco.services.wbc.config import WbcConfig
from vaeloco.services.wbc.core import WbcCore, WbcOutput
from vaeloco.shared.messages import Plan, RobotState
from vaeloco.shared.robots import get_robot, rotation_matrix_from_quat_wxyz

TICKS_PER_S = 400


@dataclass
class Trace:
    """What was measured (sim RobotState) against what was planned (row 0 of each tick's plan)."""

    t_s: list[float] = field(default_factory=list)
    base_pos_world: list[np.ndarray] = field(default_factory=list)
    base_pos_ref_world: list[np.ndarray] = field(default_factory=list)
    rot_error_rad: list[float] = field(default_factory=list)  # |log3(R_ref^T R)|
    yaw_rad: list[float] = field(default_factory=list)
    feet_world: list[np.ndarray] = field(default_factory=list)  # (4, 3) measured
    contact: list[np.ndarray] = field(default_factory=list)
    status: list[str] = field(default_factory=list)
    solve_time_s: list[float] = field(default_factory=list)
    non_foot_contacts: int = 0

    def arrays(self) -> dict[str, np.ndarray]:
        return {name: np.array(getattr(self, name)) for name in (
            "t_s", "base_pos_world", "base_pos_ref_world", "rot_error_rad", "yaw_rad",
            "feet_world", "contact", "solve_time_s")}


def record(trace: Trace, state: RobotState, plan: Plan, out: WbcOutput) -> None:
    rot = rotation_matrix_from_quat_wxyz(state.base_quat_world)
    rot_ref = rotation_matrix_from_quat_wxyz(plan.base_quat_world[0])
    trace.t_s.append(state.t)
    trace.base_pos_world.append(np.array(state.base_pos_world))
    trace.base_pos_ref_world.append(np.array(plan.base_pos_world[0]))
    trace.rot_error_rad.append(float(np.linalg.norm(pin.log3(rot_ref.T @ rot))))
    trace.yaw_rad.append(float(np.arctan2(rot[1, 0], rot[0, 0])))
    trace.feet_world.append(state.base_pos_world + state.foot_pos_base.reshape(4, 3) @ rot.T)
    trace.contact.append(np.array(state.contact))
    trace.status.append(str(out.status))
    trace.solve_time_s.append(out.solve_time_s)


def run_stand(robot: str, seconds: float, planner_config: StandPlannerConfig | None = None,
              wbc_config: WbcConfig | None = None,
              plan_filter: Callable[[Plan], Plan] | None = None) -> Trace:
    """Run the stand planner + WBC on the sim for ``seconds``; the trace of every tick.

    ``plan_filter`` changes each plan on its way to the WBC (the trace keeps the planner's).
    """
    sim = SimCore(SimConfig(robot=robot))
    planner = StandPlanner(planner_config or StandPlannerConfig(), get_robot(robot))
    wbc = WbcCore(wbc_config or WbcConfig(robot=robot))
    trace = Trace()
    state = sim.state
    for _ in range(round(seconds * TICKS_PER_S)):
        plan = planner.plan(state)
        out = wbc.step(state, plan if plan_filter is None else plan_filter(plan))
        record(trace, state, plan, out)
        sim.accept_command(out.command)
        state, _ = sim.step()
        trace.non_foot_contacts += bool(sim.backend.non_foot_ground_contacts())
    return trace
