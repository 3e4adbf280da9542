"""Zenoh adapter of the scenario: ``sim/clock`` (the robot clock, 50 Hz) in,
``operator/gait/set`` and ``sim/push`` out.

Each request goes out as JSON, exactly what a user's ``zenoh put`` sends, from the
handler of the first robot clock whose time reaches it (a step at a multiple of 20 ms of robot
time goes out at its own tick, any other up to 18.75 ms later). It takes part in lockstep
(``shared/lockstep.py``): in lockstep a step goes out at the same tick in every run. The service
exits when the scenario is done.
"""

from __future__ import annotations

import json
import logging
import threading

from vaeloco.services.scenario.core import ScenarioCore, ScenarioStep
from vaeloco.shared.clock import TICK_S
from vaeloco.shared.lockstep import LockstepParticipant
from vaeloco.shared.messages import Clock
from vaeloco.shared.runtime import ServiceRuntime

log = logging.getLogger("vaeloco.scenario")


class ScenarioNode:
    """Sends each step when the robot time of the newest state reaches it."""

    def __init__(self, runtime: ServiceRuntime, steps: list[ScenarioStep]) -> None:
        self.runtime = runtime
        self.core = ScenarioCore(steps)
        self._lock = threading.Lock()
        self._done = threading.Event()
        self._request_pub = runtime.publisher(runtime.keys.gait_set)
        self._push_pub = runtime.publisher(runtime.keys.push)
        self._lockstep = LockstepParticipant(runtime)
        runtime.subscribe(runtime.keys.clock, Clock, self._on_clock)

    def _on_clock(self, clock: Clock, _key: str) -> None:
        with self._lock:
            self.runtime.mode = "running"
            # half a tick of slack: a step on the 20 ms grid goes out at its own tick whatever
            # the rounding of the sim's accumulated time
            for step in self.core.due(clock.t + 0.5 * TICK_S):
                if step.request is not None:
                    log.info("t = %.2f s: gait request %s", clock.t, step.request)
                    self._request_pub.put_bytes(json.dumps(step.request).encode())
                else:
                    log.info("t = %.2f s: push %s", clock.t, step.push)
                    self._push_pub.put(step.push_message())
            if self.core.done:
                self._done.set()
        self._lockstep.done_until_next_clock(clock.k)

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
            self._lockstep.close()  # the publishers go with the runtime, once no handler runs


def main(robot: str, steps: list[ScenarioStep]) -> None:
    with ServiceRuntime("scenario", robot) as runtime:
        ScenarioNode(runtime, steps).run()
