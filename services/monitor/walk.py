"""The whole walking system in one process, lockstep, no Zenoh: sim + planner + WBC + operator
+ monitor cores, for calibration, the push and transfer experiments and the fast tests.

Each tick k: the operator advances its effective gait (rate limits, the monitor's override);
the planner plans for state k with that gait; the WBC turns the plan into command k; the monitor
takes state k and the same gait (and its override, if any, goes to the operator for the next
tick); the sim steps to state k + 1. Every run is repeatable for a given seed.

Planner modes: ``vae`` (the paper's VAE planner, the default of the issue) and ``expert`` (the
model-based trot planner that made the VAE's training data). The expert runs with the WBC
configuration the training data were made with (:func:`dataset_wbc_config`), so its nominal
walking is the model's training distribution.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vaeloco.services.monitor.core import MonitorConfig, MonitorCore, MonitorOutput
from vaeloco.services.operator.core import OperatorCore
from vaeloco.services.planner.expert_loop import expert_wbc_config, fall_reason
from vaeloco.services.sim.core import SimConfig, SimCore
from vaeloco.services.wbc.config import WbcConfig
from vaeloco.services.wbc.core import WbcCore
from vaeloco.shared.messages import GaitParams, Push, RobotState

PLANNER_MODES = ("vae", "expert")
RATE_HZ = 400.0
DT_S = 1.0 / RATE_HZ


def dataset_wbc_config(robot: str) -> WbcConfig:
    """The WBC the expert walks with here: the defaults without the touchdown gate, which the
    shipped data predate. (Measured since the standing footprint was fixed: the gate leaves the
    expert's walking unchanged, 20 s with random twists, seed 1, l125 ELBO p50 7.2 / max 54.8
    with it on and off alike.)"""
    return dataclasses.replace(expert_wbc_config(robot), touchdown_min_air_s=None)


def default_gait(planner: str, model_amplitude: float | None = None) -> GaitParams:
    """The nominal walking gait of a planner mode.

    ``expert``: the dataset's trot (swing 0.5 s, stance 0.075 s; paper §IV-A; amplitude 1 only
    marks it as walking). ``vae``: the cadence of the paper's disturbance experiments (swing
    0.25 s, §V-H), the dataset's stance, at the drive amplitude the model found in its data.
    """
    if planner == "expert":
        return GaitParams(swing_s=0.5, stance_s=0.075, amplitude=1.0)
    if planner == "vae":
        return GaitParams(swing_s=0.25, stance_s=0.075,
                          amplitude=1.0 if model_amplitude is None else model_amplitude)
    raise ValueError(f"planner {planner!r} is not one of {PLANNER_MODES}")


@dataclass
class TickRecord:
    """What :meth:`WalkLoop.step` returns for one tick."""

    state: RobotState  # the state the tick started from (what planner and monitor saw)
    gait: GaitParams  # the effective gait of the tick
    monitor: MonitorOutput
    fell: str | None  # why the robot counts as fallen after the step, or None


@dataclass
class WalkConfig:
    robot: str = "anymal_b"
    planner: str = "vae"
    seed: int = 0
    model_path: Path | None = None  # None: the monitor config's model
    monitor: MonitorConfig = field(default_factory=MonitorConfig)
    gait: GaitParams | None = None  # None: default_gait(planner)
    swing_s: float | None = None  # replaces the gait's swing duration (constant-cadence runs)
    friction: float = 0.8


class WalkLoop:
    """Sim, planner, WBC, operator and monitor cores stepped together."""

    def __init__(self, config: WalkConfig) -> None:
        if config.planner not in PLANNER_MODES:
            raise ValueError(f"planner {config.planner!r} is not one of {PLANNER_MODES}")
        self.config = config
        monitor_config = config.monitor
        if config.model_path is not None:
            monitor_config = dataclasses.replace(monitor_config, model_path=config.model_path)
        self.monitor = MonitorCore(monitor_config, config.robot)
        self.sim = SimCore(SimConfig(robot=config.robot, seed=config.seed,
                                     friction=config.friction))
        self.planner_mode = config.planner
        if config.planner == "expert":
            from vaeloco.services.planner.expert import ExpertPlanner, ExpertPlannerConfig
            from vaeloco.shared.robots import get_robot

            self._planner = ExpertPlanner(ExpertPlannerConfig(), get_robot(config.robot))
            self.wbc = WbcCore(dataset_wbc_config(config.robot))
            amplitude = None
        else:
            from vaeloco.services.planner.vae_planner import VaePlanner, VaePlannerConfig
            from vaeloco.shared.robots import get_robot

            # Its own model instance: the numpy encoder keeps per-stream state (sliding layer).
            self._planner = VaePlanner(VaePlannerConfig(monitor_config.model_path),
                                       get_robot(config.robot))
            self.wbc = WbcCore(WbcConfig(robot=config.robot))
            latent = self.monitor.model.latent
            amplitude = None if latent is None else latent.drive_amplitude
        self.gait0 = config.gait or default_gait(config.planner, amplitude)
        if config.swing_s is not None:
            self.gait0 = dataclasses.replace(self.gait0, swing_s=config.swing_s)
        self.operator = OperatorCore(self.gait0)
        self.state = self.sim.state
        self.overrides = 0

    @property
    def t_s(self) -> float:
        return float(self.state.t)

    def set_twist(self, vx: float, vy: float, wz: float) -> None:
        """A new twist target (the operator ramps to it)."""
        self.operator.target = dataclasses.replace(self.operator.target, vx=float(vx),
                                                   vy=float(vy), wz=float(wz))

    def set_gait(self, **fields: float) -> None:
        self.operator.target = dataclasses.replace(self.operator.target, **fields)

    def push(self, force_world: np.ndarray, duration_s: float) -> None:
        """A force on the base from the next step on."""
        self.sim.push(Push(force_world=np.asarray(force_world, dtype=float),
                           duration_s=duration_s))

    def step(self) -> TickRecord:
        state = self.state
        t_s = float(state.t)
        self.operator.tick(t_s, DT_S)
        gait = self.operator.gait
        plan = self._planner.plan(state, gait)
        output = self.wbc.step(state, plan)
        monitor = self.monitor.step(state, gait)
        if monitor.override is not None:
            self.operator.apply_override(monitor.override, t_s)
            self.overrides += 1
        self.sim.accept_command(output.command)
        self.state, _ = self.sim.step()
        return TickRecord(state, gait, monitor, fall_reason(self.sim))
