"""The closed loops the tools and tests run, built from the services' cores.

- :func:`expert_loop`: the model-based trot planner, as the dataset generator runs it;
- :func:`vae_loop`: the VAE planner with the operator, as ``vaeloco up`` runs it;
- :func:`stand_loop`: the stand planner (stand, sway, three legs);
- :func:`walk_loop`: the whole walking system with the ELBO monitor (:class:`WalkConfig`), for
  calibration and the push and transfer experiments.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

from vaeloco.closed_loop import ClosedLoop
from vaeloco.services.monitor.core import MonitorConfig, MonitorCore
from vaeloco.services.operator.core import OperatorCore
from vaeloco.services.planner.expert import ExpertPlanner, ExpertPlannerConfig
from vaeloco.services.planner.recipe import NO_DEVIATIONS, Deviations
from vaeloco.services.planner.stand import StandPlanner, StandPlannerConfig
from vaeloco.services.planner.vae_planner import VaePlanner, VaePlannerConfig
from vaeloco.services.sim.core import SimConfig, SimCore
from vaeloco.services.wbc.config import WbcConfig
from vaeloco.services.wbc.core import WbcCore
from vaeloco.shared.messages import DEFAULT_RECIPE, GaitParams
from vaeloco.shared.model_paths import DEFAULT_MODEL
from vaeloco.shared.robots import get_robot
from vaeloco.shared.vae_model import VaeModel

PLANNER_MODES = ("vae", "expert")  # what walk_loop walks with


def expert_wbc_config(robot: str, swing_kp: float | None = None) -> WbcConfig:
    """The WBC configuration the expert runs with: the defaults (those of ``vaeloco up``), or
    with the joint PD's swing kp [N m/rad] replaced (the dataset records the one it used)."""
    config = WbcConfig(robot=robot)
    if swing_kp is None:
        return config
    return dataclasses.replace(config, drives=dataclasses.replace(config.drives,
                                                                  swing_kp=swing_kp))


def dataset_wbc_config(robot: str) -> WbcConfig:
    """The WBC the expert walks with in :func:`walk_loop`: the defaults without the touchdown
    gate, which the shipped data predate. (Measured since the standing footprint was fixed: the
    gate leaves the expert's walking unchanged, 20 s with random twists, seed 1, l125 ELBO p50
    7.2 / max 54.8 with it on and off alike.)"""
    return dataclasses.replace(expert_wbc_config(robot), touchdown_min_air_s=None)


def expert_loop(robot: str, seed: int = 0, planner_config: ExpertPlannerConfig | None = None,
                wbc_config: WbcConfig | None = None) -> ClosedLoop:
    """Sim + ExpertPlanner + WBC; the gait is passed to each step (no operator)."""
    sim = SimCore(SimConfig(robot=robot, seed=seed))
    planner = ExpertPlanner(planner_config or ExpertPlannerConfig(), get_robot(robot))
    return ClosedLoop(sim, planner, WbcCore(wbc_config or expert_wbc_config(robot)))


def vae_loop(robot: str, model_path: Path = DEFAULT_MODEL, seed: int = 0,
             model: VaeModel | None = None,
             planner_config: VaePlannerConfig | None = None) -> ClosedLoop:
    """Sim + VaePlanner + WBC + operator; gait requests go through :meth:`ClosedLoop.request`."""
    sim = SimCore(SimConfig(robot=robot, seed=seed))
    config = planner_config or VaePlannerConfig(model_path=Path(model_path))
    planner = VaePlanner(config, get_robot(robot), model=model)
    return ClosedLoop(sim, planner, WbcCore(WbcConfig(robot=robot)), OperatorCore())


def stand_loop(robot: str, planner_config: StandPlannerConfig | None = None,
               wbc_config: WbcConfig | None = None) -> ClosedLoop:
    """Sim + StandPlanner + WBC."""
    sim = SimCore(SimConfig(robot=robot))
    planner = StandPlanner(planner_config or StandPlannerConfig(), get_robot(robot))
    return ClosedLoop(sim, planner, WbcCore(wbc_config or WbcConfig(robot=robot)))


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
class WalkConfig:
    robot: str = "anymal_b"
    planner: str = "vae"  # the paper's VAE planner, or the expert that made its training data
    seed: int = 0
    model_path: Path | None = None  # None: the monitor config's model
    recipe: str = DEFAULT_RECIPE  # the VAE planner's latent recipe
    deviations: Deviations = NO_DEVIATIONS  # the VAE planner's departures from the paper (ours)
    monitor: MonitorConfig = field(default_factory=MonitorConfig)
    gait: GaitParams | None = None  # None: default_gait(planner)
    swing_s: float | None = None  # replaces the gait's swing duration (constant-cadence runs)
    friction: float = 0.8


def walk_loop(config: WalkConfig) -> ClosedLoop:
    """Sim, planner, WBC, operator and monitor. The expert runs with the WBC configuration the
    training data were made with (:func:`dataset_wbc_config`), so its nominal walking is the
    model's training distribution; the VAE planner gets its own model instance (the numpy
    encoder keeps per-stream state)."""
    if config.planner not in PLANNER_MODES:
        raise ValueError(f"planner {config.planner!r} is not one of {PLANNER_MODES}")
    monitor_config = config.monitor
    if config.model_path is not None:
        monitor_config = dataclasses.replace(monitor_config, model_path=config.model_path)
    monitor = MonitorCore(monitor_config, config.robot)
    sim = SimCore(SimConfig(robot=config.robot, seed=config.seed, friction=config.friction))
    robot = get_robot(config.robot)
    if config.planner == "expert":
        planner = ExpertPlanner(ExpertPlannerConfig(), robot)
        wbc = WbcCore(dataset_wbc_config(config.robot))
        amplitude = None
    else:
        planner = VaePlanner(VaePlannerConfig(monitor_config.model_path, recipe=config.recipe,
                                              **config.deviations.as_dict()),
                             robot)
        wbc = WbcCore(WbcConfig(robot=config.robot))
        latent = monitor.model.latent
        amplitude = None if latent is None else latent.drive_amplitude
    gait0 = config.gait or default_gait(config.planner, amplitude)
    if config.swing_s is not None:
        gait0 = dataclasses.replace(gait0, swing_s=config.swing_s)
    return ClosedLoop(sim, planner, wbc, OperatorCore(gait0), monitor)
