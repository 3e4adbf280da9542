"""Zenoh adapter of the scenario: ``sim/state`` (the robot clock) in, ``operator/gait/set`` and
``sim/push`` out.

Each request goes out as JSON, exactly what a user's ``zenoh put`` sends, from the
handler of the first state whose robot time reaches it. It takes part in lockstep
(``shared/lockstep.py``): in lockstep a step goes out at the same tick in every run. The service
exits when the scenario is done.
"""

from __future__ import annotations

import json
import logging
import threading

from vaeloco.services.scenario.core import ScenarioCore, ScenarioStep
from vaeloco.shared.lockstep import LockstepParticipant
from vaeloco.shared.messages import RobotState, encode
from vaeloco.shared.runtime import ServiceRuntime

log = logging.getLogger("vaeloco.scenario")


class ScenarioNode:
    """Sends each step when the robot time of the newest state reaches it."""

    def __init__(self, runtime: ServiceRuntime, steps: list[ScenarioStep]) -> None:
        self.runtime = runtime
        self.core = ScenarioCore(steps)
        self._lock = threading.Lock()
        self._done = threading.Event()
        self._request_pub = runtime.session.declare_publisher(runtime.keys.gait_set)
        self._push_pub = runtime.session.declare_publisher(runtime.keys.push)
        self._lockstep = LockstepParticipant(runtime)
        runtime.subscribe(runtime.keys.state, RobotState, self._on_state)

    def _on_state(self, state: RobotState, _key: str) -> None:
        with self._lock:
            self.runtime.mode = "running"
            for step in self.core.due(state.t):
                if step.request is not None:
                    log.info("t = %.2f s: gait request %s", state.t, step.request)
                    self._request_pub.put(json.dumps(step.request).encode())
                else:
                    log.info("t = %.2f s: push %s", state.t, step.push)
                    self._push_pub.put(encode(step.push_message()))
            if self.core.done:
                self._done.set()
        self._lockstep.done(state.k)

    def run(self) -> None:
        """Until the scenario is done (or the service is stopped)."""
        runtime = self.runtime
        runtime.mode = "waiting"
        runtime.ready()
        try:
            while runtime.running and not self.core.done:
                self._done.wait(timeout=0.1)
            runtime.mode = "done"
        finally:
            self._lockstep.close()
            self._request_pub.undeclare()
            self._push_pub.undeclare()


def main(robot: str, steps: list[ScenarioStep]) -> None:
    with ServiceRuntime("scenario", robot) as runtime:
        ScenarioNode(runtime, steps).run()
