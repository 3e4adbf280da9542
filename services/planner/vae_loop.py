"""The VAE planner in closed loop, in one process, lockstep: each tick planner -> WBC -> sim.

The in-process twin of the distributed ``vaeloco up`` (same cores, no Zenoh): used by the
closed-loop tests, calibration and experiments. Everything is measured from the sim's
RobotState; the planner only contributes its plan.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from services.planner.expert_loop import fall_reason
from services.planner.vae_planner import DEFAULT_MODEL, VaePlanner, VaePlannerConfig
from services.sim.core import SimConfig, SimCore
from services.wbc.config import WbcConfig
from services.wbc.core import WbcCore, WbcOutput
from shared.messages import GaitParams, Plan, Push, RobotState
from shared.robots import get_robot
from shared.vae_model import VaeModel


class VaeLoop:
    """SimCore + VaePlanner + WbcCore for one robot, stepped together."""

    def __init__(self, robot: str, model_path: Path = DEFAULT_MODEL, seed: int = 0,
                 model: VaeModel | None = None,
                 planner_config: VaePlannerConfig | None = None) -> None:
        self.robot = robot
        self.sim = SimCore(SimConfig(robot=robot, seed=seed))
        config = planner_config or VaePlannerConfig(model_path=Path(model_path))
        self.planner = VaePlanner(config, get_robot(robot), model=model)
        self.wbc = WbcCore(WbcConfig(robot=robot))
        self.state: RobotState = self.sim.state
        self.plan: Plan | None = None
        self.output: WbcOutput | None = None

    def step(self, gait: GaitParams) -> tuple[RobotState, Plan, RobotState]:
        """One tick: plan and command for the current state, then step the sim.

        Returns the state the tick started from, its plan, and the state after the step.
        """
        state = self.state
        plan = self.planner.plan(state, gait)
        self.output = self.wbc.step(state, plan)
        self.sim.accept_command(self.output.command)
        self.state, _ = self.sim.step()
        self.plan = plan
        return state, plan, self.state

    def push(self, force_world: np.ndarray, duration_s: float) -> None:
        self.sim.push(Push(force_world=np.asarray(force_world, dtype=float),
                           duration_s=duration_s))

    def fall_reason(self) -> str | None:
        return fall_reason(self.sim)
