"""Zenoh adapter of the planner: ``sim/state`` + ``operator/gait`` in, ``planner/plan`` out.

One plan per state (states that pile up are skipped, newest first; the ``vae`` planner still
observes every state, in the Zenoh thread, since its encoder window needs each one). Modes:
``stand`` holds, sways or lifts a foot (:mod:`vaeloco.services.planner.stand`); ``expert`` is the
model-based trot planner (:mod:`services.planner.expert`) and ``vae`` plans in the learned latent
space (:mod:`services.planner.vae_planner`); both follow the operator's effective gait parameters
(queried once at start, then followed on every change).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from vaeloco.services.planner.stand import StandPlanner, StandPlannerConfig
from vaeloco.shared.mailbox import Mailbox
from vaeloco.shared.messages import GaitParams, Plan, PlannerLatent, RobotState
from vaeloco.shared.robots import get_robot
from vaeloco.shared.runtime import ServiceRuntime

log = logging.getLogger("vaeloco.planner")
PLANNER_MODES = ("stand", "expert", "vae")
PlanFunction = Callable[[RobotState, GaitParams], Plan]


@dataclass
class PlannerParts:
    """What the node calls: ``plan`` per plan; ``observe`` (if any) with every state; ``latent``
    (if any) after each plan, for ``planner/latent``."""

    plan: PlanFunction
    observe: Callable[[RobotState], None] | None = None
    latent: Callable[[int], PlannerLatent | None] | None = None


def make_planner(mode: str, robot: str, stand_config: StandPlannerConfig | None = None,
                 model_path: str | None = None, recipe: str = "quadrature") -> PlannerParts:
    if mode == "stand":
        stand = StandPlanner(stand_config or StandPlannerConfig(), get_robot(robot))
        return PlannerParts(lambda state, _gait: stand.plan(state))
    if mode == "expert":
        from vaeloco.services.planner.expert import ExpertPlanner, ExpertPlannerConfig

        return PlannerParts(ExpertPlanner(ExpertPlannerConfig(), get_robot(robot)).plan)
    if mode == "vae":
        from vaeloco.services.planner.vae_planner import VaePlanner, VaePlannerConfig

        paths = {} if model_path is None else {"model_path": Path(model_path)}
        config = VaePlannerConfig(recipe=recipe, **paths)
        vae = VaePlanner(config, get_robot(robot))
        log.info("vae planner: recipe %s, model %s: writes latent dims %s (drive dim %d), the "
                 "encoder gives the rest", recipe, config.model_path, list(vae.written_dims),
                 vae.latent.drive_dim)
        return PlannerParts(vae.plan, vae.observe, vae.latent_message)
    raise ValueError(f"planner mode {mode!r} is not one of {PLANNER_MODES}")


def run_planner(runtime: ServiceRuntime, parts: PlannerParts, mode: str) -> None:
    keys = runtime.keys
    states: Mailbox[RobotState] = Mailbox()
    gait_lock = threading.Lock()
    planner_lock = threading.Lock()  # observe (Zenoh thread) vs plan (loop thread)
    gait = [GaitParams()]

    def on_state(state: RobotState, _key: str) -> None:
        if parts.observe is not None:
            with planner_lock:
                parts.observe(state)
        states.put(state)

    def on_gait(new: GaitParams, _key: str) -> None:
        with gait_lock:
            gait[0] = new

    plan_pub = runtime.publisher(keys.plan, express=True)
    latent_pub = None if parts.latent is None else runtime.publisher(keys.latent, drop=True)
    runtime.subscribe(keys.state, RobotState, on_state)
    runtime.subscribe(keys.gait, GaitParams, on_gait)
    initial = runtime.query(runtime.keys.gait, GaitParams)
    if initial is not None:
        on_gait(initial, keys.gait)
    runtime.mode = mode
    runtime.ready()
    while runtime.running:
        state = states.take(timeout_s=0.1)
        if state is None:
            continue
        t0 = time.perf_counter()
        with gait_lock:
            current_gait = gait[0]
        with planner_lock:
            plan = parts.plan(state, current_gait)
            latent = None if parts.latent is None else parts.latent(plan.seq)
        plan_pub.put(plan)
        if latent is not None:
            latent_pub.put(latent)
        runtime.timer.record(time.perf_counter() - t0)


def main(robot: str, mode: str = "stand", stand_config: StandPlannerConfig | None = None,
         model_path: str | None = None, recipe: str = "quadrature") -> None:
    parts = make_planner(mode, robot, stand_config, model_path, recipe)
    with ServiceRuntime("planner", robot, priority="realtime") as runtime:
        run_planner(runtime, parts, mode)
