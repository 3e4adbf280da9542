"""Zenoh adapter of the planner: ``sim/state`` in, ``planner/plan`` out, one plan per state.

Mode ``stand`` (the only one so far) holds, sways or lifts a foot (``StandPlannerConfig``).
"""

from __future__ import annotations

import logging
import time

from services.planner.stand import StandPlanner, StandPlannerConfig
from shared.mailbox import Mailbox
from shared.messages import RobotState
from shared.robots import get_robot
from shared.runtime import ServiceRuntime

log = logging.getLogger("vaeloco.planner")
PLANNER_MODES = ("stand",)


def run_planner(runtime: ServiceRuntime, planner: StandPlanner) -> None:
    """Plan for every new state until stopped (states that pile up are skipped, newest first)."""
    keys = runtime.keys
    states: Mailbox[RobotState] = Mailbox()
    plan_pub = runtime.publisher(keys.plan, express=True)
    runtime.subscribe(keys.state, RobotState, lambda state, _key: states.put(state))
    runtime.mode = "stand"
    runtime.ready()
    while runtime.running:
        state = states.take(timeout_s=0.1)
        if state is None:
            continue
        t0 = time.perf_counter()
        plan = planner.plan(state)
        plan_pub.put(plan)
        runtime.timer.record(time.perf_counter() - t0)


def main(robot: str, mode: str = "stand", config: StandPlannerConfig | None = None) -> None:
    if mode not in PLANNER_MODES:
        raise ValueError(f"planner mode {mode!r} is not one of {PLANNER_MODES}")
    with ServiceRuntime("planner", robot, priority="realtime") as runtime:
        run_planner(runtime, StandPlanner(config or StandPlannerConfig(), get_robot(robot)))
