"""Zenoh adapter of the scenario: ``sim/state`` (the robot clock) in, ``operator/gait/set`` out.

Each step goes out as a JSON request, exactly what a user's ``zenoh put`` sends, once the robot
time of the newest state reaches it. The service exits when the scenario is done.
"""

from __future__ import annotations

import json
import logging

from vaeloco.services.scenario.core import ScenarioCore, ScenarioStep
from vaeloco.shared.mailbox import Mailbox
from vaeloco.shared.messages import RobotState
from vaeloco.shared.runtime import ServiceRuntime

log = logging.getLogger("vaeloco.scenario")


def run_scenario(runtime: ServiceRuntime, steps: list[ScenarioStep]) -> None:
    core = ScenarioCore(steps)
    states: Mailbox[RobotState] = Mailbox()
    request_pub = runtime.session.declare_publisher(runtime.keys.gait_set)
    runtime.subscribe(runtime.keys.state, RobotState, lambda state, _key: states.put(state))
    runtime.mode = "waiting"
    runtime.ready()
    try:
        while runtime.running and not core.done:
            state = states.take(timeout_s=0.1)
            if state is None:
                continue
            runtime.mode = "running"
            for step in core.due(state.t):
                log.info("t = %.2f s: gait request %s", state.t, step.request)
                request_pub.put(json.dumps(step.request).encode())
        runtime.mode = "done"
    finally:
        request_pub.undeclare()


def main(robot: str, steps: list[ScenarioStep]) -> None:
    with ServiceRuntime("scenario", robot) as runtime:
        run_scenario(runtime, steps)
