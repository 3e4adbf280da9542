"""The expert in closed loop, in one process, lockstep: each tick planner -> WBC -> sim.

Used by the dataset generator, the closed-loop tests and the benchmark (no Zenoh). Everything is
measured from the sim's RobotState; the planner only contributes its plan and planned contact.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from services.planner.expert import ExpertPlanner, ExpertPlannerConfig
from services.sim.core import SimConfig, SimCore
from services.wbc.config import WbcConfig
from services.wbc.core import WbcCore
from shared.messages import GaitParams, Plan, Push, RobotState
from shared.robots import get_robot

MIN_BASE_HEIGHT_M = 0.3  # below this the robot has fallen (the criterion)
# ANYmal B's shank collision cylinder ends 23 mm below the foot sphere's centre and grazes the
# ground in a loaded stance; a shank contact this close to its foot centre is not a fall.
FOOT_GRAZE_RADIUS_M = 0.06
# The WBC holds q_ref = q + qd dt + qdd dt^2 / 2 (the end-of-tick state) over the whole tick, so
# its joint PD adds about kp dt / 2 * qd: negative damping, 0.1 N m s/rad at the default swing
# kp of 80 N m/rad, which runs the light swing legs ~10 ms ahead of the plan (early touch-downs).
# The expert uses a softer swing PD (ours, until the WBC takes the tick-average reference).
EXPERT_SWING_KP = 20.0  # N m/rad


def expert_wbc_config(robot: str) -> WbcConfig:
    """The WBC configuration the expert runs with: the defaults, swing PD kp EXPERT_SWING_KP."""
    config = WbcConfig(robot=robot)
    return dataclasses.replace(config, drives=dataclasses.replace(config.drives,
                                                                  swing_kp=EXPERT_SWING_KP))


def fall_reason(sim: SimCore, min_base_height_m: float = MIN_BASE_HEIGHT_M) -> str | None:
    """Why the robot counts as fallen (None if it has not): base too low, or a body other than
    a foot touching the ground (base, hip, thigh, or a shank away from its foot)."""
    state = sim.state
    if state.base_pos_world[2] < min_base_height_m:
        return f"base height {state.base_pos_world[2]:.3f} m < {min_base_height_m} m"
    backend = sim.backend
    model, data, idx = backend.model, backend.data, backend.idx
    foot_geoms = set(idx.foot_geom_ids.tolist())
    foot_bodies = idx.foot_body_ids.tolist()
    for i in range(data.ncon):
        contact = data.contact[i]
        if idx.ground_geom_id not in (contact.geom1, contact.geom2):
            continue
        other = contact.geom2 if contact.geom1 == idx.ground_geom_id else contact.geom1
        if other in foot_geoms:
            continue
        body = int(model.geom_bodyid[other])
        if body in foot_bodies:
            foot_centre = data.site_xpos[idx.foot_site_ids[foot_bodies.index(body)]]
            if np.linalg.norm(contact.pos - foot_centre) < FOOT_GRAZE_RADIUS_M:
                continue
        return f"{model.body(body).name} touches the ground"
    return None


@dataclass
class LoopTiming:
    """Wall time spent per part of the loop [s] (lists, one entry per tick)."""

    planner_s: list[float] = field(default_factory=list)
    wbc_s: list[float] = field(default_factory=list)
    sim_s: list[float] = field(default_factory=list)


class ExpertLoop:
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

    def push(self, force_world: np.ndarray, duration_s: float) -> None:
        self.sim.push(Push(force_world=np.asarray(force_world, dtype=float),
                           duration_s=duration_s))

    def fall_reason(self) -> str | None:
        return fall_reason(self.sim)
