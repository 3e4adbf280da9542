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


class ScenarioNode:
    """Sends each step when the robot time of the newest state reaches it."""

    def __init__(self, runtime: ServiceRuntime, steps: list[ScenarioStep]) -> None:
        self.runtime = runtime
        self.core = ScenarioCore(steps)
        self._states: Mailbox[RobotState] = Mailbox()
        self._request_pub = runtime.session.declare_publisher(runtime.keys.gait_set)
        runtime.subscribe(runtime.keys.state, RobotState, self._on_state)

    def _on_state(self, state: RobotState, _key: str) -> None:
        self._states.put(state)

    def run(self) -> None:
        """Until the scenario is done (or the service is stopped)."""
        runtime, core = self.runtime, self.core
        runtime.mode = "waiting"
        runtime.ready()
        try:
            while runtime.running and not core.done:
                state = self._states.take(timeout_s=0.1)
                if state is None:
                    continue
                runtime.mode = "running"
                for step in core.due(state.t):
                    log.info("t = %.2f s: gait request %s", state.t, step.request)
                    self._request_pub.put(json.dumps(step.request).encode())
            runtime.mode = "done"
        finally:
            self._request_pub.undeclare()


def main(robot: str, steps: list[ScenarioStep]) -> None:
    with ServiceRuntime("scenario", robot) as runtime:
        ScenarioNode(runtime, steps).run()
