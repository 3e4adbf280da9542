"""The expert in closed loop, in one process, lockstep: each tick planner -> WBC -> sim.

Used by the dataset generator, the closed-loop tests and the benchmark (no Zenoh). Everything is
measured from the sim's RobotState; the planner only contributes its plan and planned contact.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from vaeloco.services.planner.expert import ExpertPlanner, ExpertPlannerConfig
from vaeloco.services.sim.core import SimConfig, SimCore
from vaeloco.services.wbc.config import WbcConfig
from vaeloco.services.wbc.core import WbcCore
from vaeloco.shared.messages import GaitParams, Plan, Push, RobotState
from vaeloco.shared.robots import get_robot

MIN_BASE_HEIGHT_M = 0.3  # below this the robot has fallen (the criterion)


def expert_wbc_config(robot: str, swing_kp: float | None = None) -> WbcConfig:
    """The WBC configuration the expert runs with: the defaults (those of ``vaeloco up``), or
    with the joint PD's swing kp [N m/rad] replaced (the dataset records the one it used)."""
    config = WbcConfig(robot=robot)
    if swing_kp is None:
        return config
    return dataclasses.replace(config, drives=dataclasses.replace(config.drives,
                                                                  swing_kp=swing_kp))


def fall_reason(sim: SimCore, min_base_height_m: float = MIN_BASE_HEIGHT_M) -> str | None:
    """Why the robot counts as fallen (None if it has not): base too low, or a body other than
    a foot sphere touching the ground (base, hip, thigh or shank)."""
    state = sim.state
    if state.base_pos_world[2] < min_base_height_m:
        return f"base height {state.base_pos_world[2]:.3f} m < {min_base_height_m} m"
    backend = sim.backend
    model, data, idx = backend.model, backend.data, backend.idx
    foot_geoms = set(idx.foot_geom_ids.tolist())
    for i in range(data.ncon):
        contact = data.contact[i]
        if idx.ground_geom_id not in (contact.geom1, contact.geom2):
            continue
        other = contact.geom2 if contact.geom1 == idx.ground_geom_id else contact.geom1
        if other in foot_geoms:
            continue
        return f"{model.body(int(model.geom_bodyid[other])).name} touches the ground"
    return None


@dataclass
class LoopTiming:
    """Wall time spent per part of the loop [s] (lists, one entry per tick)."""

    planner_s: list[float] = field(default_factory=list)
    wbc_s: list[float] = field(default_factory=list)
    sim_s: list[float] = field(default_factory=list)


class SimLoop:
    """What every in-process closed loop shares: the sim, pushes, the fall check."""

    sim: SimCore

    def push(self, force_world: np.ndarray, duration_s: float) -> None:
        """A constant force [N, world frame] on the base for ``duration_s``."""
        self.sim.push(Push(force_world=np.asarray(force_world, dtype=float),
                           duration_s=duration_s))

    def fall_reason(self) -> str | None:
        return fall_reason(self.sim)


class ExpertLoop(SimLoop):
    """SimCore + ExpertPlanner + WbcCore for one robot, stepped together."""

    def __init__(self, robot: str, seed: int = 0,
                 planner_config: ExpertPlannerConfig | None = None,
                 wbc_config: WbcConfig | None = None, record_timing: bool = False) -> None:
        self.robot = robot
        self.sim = SimCore(SimConfig(robot=robot, seed=seed))
        self.planner = ExpertPlanner(planner_config or ExpertPlannerConfig(), get_robot(robot))
        self.wbc = WbcCore(wbc_config or expert_wbc_config(robot))
        self.state: RobotState = self.sim.state
        self.plan: Plan | None = None
        self.timing = LoopTiming() if record_timing else None

    def step(self, gait: GaitParams) -> tuple[RobotState, Plan, RobotState]:
        """One tick: plan and command for the current state, then step the sim.

        Returns the state the tick started from, its plan, and the state after the step.
        """
        state = self.state
        t0 = time.perf_counter()
        plan = self.planner.plan(state, gait)
        t1 = time.perf_counter()
        output = self.wbc.step(state, plan)
        t2 = time.perf_counter()
        self.sim.accept_command(output.command)
        self.state, _ = self.sim.step()
        if self.timing is not None:
            self.timing.planner_s.append(t1 - t0)
            self.timing.wbc_s.append(t2 - t1)
            self.timing.sim_s.append(time.perf_counter() - t2)
        self.plan = plan
        return state, plan, self.state
