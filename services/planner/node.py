"""Zenoh adapter of the planner: ``sim/state`` + ``operator/gait`` (+ ``sim/reset``) in,
``planner/plan`` out.

One plan per state (states that pile up are skipped, newest first; the ``vae`` planner still
observes every state, in the Zenoh thread, since its encoder window needs each one). Modes:
``stand`` holds, sways or lifts a foot (:mod:`vaeloco.services.planner.stand`); ``expert`` is the
model-based trot planner (:mod:`services.planner.expert`) and ``vae`` plans in the learned latent
space (:mod:`services.planner.vae_planner`); both follow the operator's effective gait parameters
(queried once at start, then followed on every change; each plan uses the gait in effect when
its state arrived, which in lockstep makes a gait change land at the same tick in every run:
``shared/lockstep.py``). A ``sim/reset`` resets the plan
source at the first state at the reset pose (:mod:`services.planner.reset_watch`): the stand
planner captures the new stance, the expert starts its walk anew, the VAE planner refills its
encoder window.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from vaeloco.services.planner.recipe import NO_DEVIATIONS, Deviations
from vaeloco.services.planner.reset_watch import ResetWatch
from vaeloco.services.planner.stand import StandPlanner, StandPlannerConfig
from vaeloco.shared.mailbox import Mailbox
from vaeloco.shared.messages import (
    DEFAULT_RECIPE,
    GaitParams,
    Plan,
    PlannerLatent,
    Reset,
    RobotState,
)
from vaeloco.shared.robots import get_robot
from vaeloco.shared.runtime import ServiceRuntime

log = logging.getLogger("vaeloco.planner")
PLANNER_MODES = ("stand", "expert", "vae")
PlanFunction = Callable[[RobotState, GaitParams], Plan]


@dataclass
class PlannerParts:
    """What the node calls: ``plan`` per plan; ``reset`` on a sim reset; ``observe`` (if any)
    with every state; ``latent`` (if any) after each plan, for ``planner/latent``."""

    plan: PlanFunction
    reset: Callable[[], None]
    observe: Callable[[RobotState], None] | None = None
    latent: Callable[[int], PlannerLatent | None] | None = None


def make_planner(mode: str, robot: str, stand_config: StandPlannerConfig | None = None,
                 model_path: str | None = None, recipe: str = DEFAULT_RECIPE,
                 deviations: Deviations = NO_DEVIATIONS) -> PlannerParts:
    if mode == "stand":
        stand = StandPlanner(stand_config or StandPlannerConfig(), get_robot(robot))
        return PlannerParts(stand.plan, stand.reset)
    if mode == "expert":
        from vaeloco.services.planner.expert import ExpertPlanner, ExpertPlannerConfig

        expert = ExpertPlanner(ExpertPlannerConfig(), get_robot(robot))
        return PlannerParts(expert.plan, expert.reset)
    if mode == "vae":
        from vaeloco.services.planner.vae_planner import VaePlanner, VaePlannerConfig

        paths = {} if model_path is None else {"model_path": Path(model_path)}
        config = VaePlannerConfig(recipe=recipe, **deviations.as_dict(), **paths)
        vae = VaePlanner(config, get_robot(robot))
        log.info("vae planner: recipe %s, model %s: writes latent dims %s (drive dim %d), the "
                 "encoder gives the rest", recipe, config.model_path, list(vae.written_dims),
                 vae.latent.drive_dim)
        if vae.deviation_names:
            log.info("vae planner: our deviations from the paper: %s", vae.deviation_names)
        if vae.cadence is not None:
            log.info("vae planner: cadence map on: drive swing %s s for commanded %s s",
                     [round(vae.drive_swing_s(s), 4) for s in (0.5, 0.25, 0.125)],
                     [0.5, 0.25, 0.125])
        return PlannerParts(vae.plan, vae.reset, vae.observe, vae.latent_message)
    raise ValueError(f"planner mode {mode!r} is not one of {PLANNER_MODES}")


class PlannerNode:
    """One plan per state from the plan source; every state observed in order."""

    def __init__(self, runtime: ServiceRuntime, parts: PlannerParts, mode: str) -> None:
        self.runtime = runtime
        self.parts = parts
        self.mode = mode
        keys = runtime.keys
        self._states: Mailbox[tuple[RobotState, GaitParams]] = Mailbox()
        self._gait_lock = threading.Lock()
        self._planner_lock = threading.Lock()  # observe (Zenoh thread) vs plan (loop thread)
        self._gait = GaitParams()
        self._resets = ResetWatch()
        self._plan_seq = 0
        self._last_plan: Plan | None = None
        self._last_seen: tuple[int, float] = (-1, -1.0)  # (k, t) of the newest state
        self._plan_pub = runtime.publisher(keys.plan, express=True)
        self._latent_pub = (None if parts.latent is None else
                            runtime.publisher(keys.latent, drop=True))
        runtime.subscribe(keys.state, RobotState, self._on_state)
        runtime.subscribe(keys.reset, Reset, self._on_reset)
        runtime.follow(keys.gait, GaitParams, self._on_gait)

    # ------------------------------------------------------------------ Zenoh threads
    def _on_state(self, state: RobotState, _key: str) -> None:
        with self._planner_lock:
            if (state.k, state.t) == self._last_seen:
                # The same state again (a lockstep sim that waited too long for someone): the
                # plan made for it (or on its way), not a second one (the VAE's window and
                # filter would take the state twice: a different run).
                if self._last_plan is not None and self._last_plan.k == state.k:
                    self._plan_pub.put(self._last_plan)
                return
            self._last_seen = (state.k, state.t)
            if self._resets.due(state):
                self.parts.reset()
                log.info("sim reset seen at tick %d: planner reset", state.k)
            if self.parts.observe is not None:
                self.parts.observe(state)
        with self._gait_lock:
            gait = self._gait
        self._states.put((state, gait))

    def _on_reset(self, reset: Reset, _key: str) -> None:
        with self._planner_lock:
            self._resets.request(reset)

    def _on_gait(self, gait: GaitParams, _key: str) -> None:
        with self._gait_lock:
            self._gait = gait

    # ------------------------------------------------------------------ loop thread
    def run(self) -> None:
        """Serve until stopped."""
        runtime = self.runtime
        runtime.mode = self.mode
        runtime.ready()
        while runtime.running:
            item = self._states.take(timeout_s=0.1)
            if item is None:
                continue
            t0 = time.perf_counter()
            state, gait = item
            with self._planner_lock:
                if self._resets.stale(state):  # taken before the reset it predates took effect
                    continue
                plan = self.parts.plan(state, gait)
                # One sequence per sender: it must not restart when the VAE planner's warm-up
                # stand plans give way to its own (the log and its readers count gaps by it).
                self._plan_seq += 1
                plan = dataclasses.replace(plan, seq=self._plan_seq)
                latent = None if self.parts.latent is None else self.parts.latent(plan.seq)
                self._last_plan = plan
            self._plan_pub.put(plan)
            if latent is not None:
                self._latent_pub.put(latent)
            runtime.timer.record(time.perf_counter() - t0)


def main(robot: str, mode: str = "stand", stand_config: StandPlannerConfig | None = None,
         model_path: str | None = None, recipe: str = DEFAULT_RECIPE,
         deviations: Deviations = NO_DEVIATIONS) -> None:
    parts = make_planner(mode, robot, stand_config, model_path, recipe, deviations)
    with ServiceRuntime("planner", robot, priority="realtime") as runtime:
        PlannerNode(runtime, parts, mode).run()
