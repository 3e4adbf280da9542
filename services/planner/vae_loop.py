"""The VAE planner in closed loop, in one process, lockstep: each tick planner -> WBC -> sim.

The in-process twin of the distributed ``vaeloco up`` (same cores, no Zenoh): used by the
closed-loop tests, calibration and experiments. Everything is measured from the sim's
RobotState; the planner only contributes its plan. Gait requests go through an OperatorCore,
the one writer of the effective gait (validation, rate limits), advanced once per tick.
"""

from __future__ import annotations

import json
from pathlib import Path

from vaeloco.services.operator.core import OperatorCore
from vaeloco.services.planner.expert_loop import SimLoop
from vaeloco.services.planner.vae_planner import DEFAULT_MODEL, VaePlanner, VaePlannerConfig
from vaeloco.services.sim.core import SimConfig, SimCore
from vaeloco.services.wbc.config import WbcConfig
from vaeloco.services.wbc.core import WbcCore, WbcOutput
from vaeloco.shared.messages import GaitParams, Plan, RobotState
from vaeloco.shared.robots import get_robot
from vaeloco.shared.vae_model import VaeModel

DT_S = 1.0 / 400.0  # one control tick


class VaeLoop(SimLoop):
    """SimCore + VaePlanner + WbcCore for one robot, stepped together."""

    def __init__(self, robot: str, model_path: Path = DEFAULT_MODEL, seed: int = 0,
                 model: VaeModel | None = None,
                 planner_config: VaePlannerConfig | None = None) -> None:
        self.robot = robot
        self.sim = SimCore(SimConfig(robot=robot, seed=seed))
        config = planner_config or VaePlannerConfig(model_path=Path(model_path))
        self.planner = VaePlanner(config, get_robot(robot), model=model)
        self.wbc = WbcCore(WbcConfig(robot=robot))
        self.operator = OperatorCore()
        self.state: RobotState = self.sim.state
        self.plan: Plan | None = None
        self.output: WbcOutput | None = None

    def request(self, **fields: float) -> GaitParams:
        """A gait request to the operator (as ``operator/gait/set`` carries); its new target."""
        return self.operator.apply_request(json.dumps(fields).encode())

    def step(self, gait: GaitParams | None = None) -> tuple[RobotState, Plan, RobotState]:
        """One tick: plan and command for the current state, then step the sim.

        ``gait``: the gait of this tick; None = the operator's effective gait, advanced by one
        tick first. Returns the state the tick started from, its plan, and the state after it.
        """
        state = self.state
        if gait is None:
            self.operator.tick(state.t, DT_S)
            gait = self.operator.gait
        plan = self.planner.plan(state, gait)
        self.output = self.wbc.step(state, plan)
        self.sim.accept_command(self.output.command)
        self.state, _ = self.sim.step()
        self.plan = plan
        return state, plan, self.state
