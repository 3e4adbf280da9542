"""Zenoh adapter of the operator: ``operator/gait/set``, ``monitor/override`` and ``sim/clock``
in, ``operator/gait`` out (on every change, and to queries: ``vaeloco gait get``).

The operator runs on robot time, as the scenario and the monitor do: the effective gait moves
towards its target at every robot clock (``sim/clock``, every ``CLOCK_TICKS`` = 8 states, 50 Hz
of robot time), in the handler of that clock, so its rate limits ramp per second of robot time
and the monitor's override lasts its ``expiry_s`` of robot time from the update that applies it,
in real time and in lockstep alike. It needs the time only, so it reads the 50 Hz clock, not the
400 Hz state. Before the first clock (no robot up yet) it runs on wall time, so a gait can be set
and read without a sim. It takes part in lockstep (``shared/lockstep.py``): each update's gait
goes out before its tick is done, and that tick covers the states up to the next clock (nothing
the operator decides can change in between).
"""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path

import zenoh

from vaeloco.services.operator.core import OperatorCore
from vaeloco.services.operator.envelope import envelope_for
from vaeloco.services.planner.recipe import NO_DEVIATIONS, Deviations
from vaeloco.shared.clock import CLOCK_TICKS, TICK_S
from vaeloco.shared.lockstep import LockstepParticipant
from vaeloco.shared.messages import DEFAULT_RECIPE, Clock, GaitOverride, GaitParams, encode
from vaeloco.shared.runtime import ServiceRuntime

log = logging.getLogger("vaeloco.operator")

UPDATE_PERIOD_S = CLOCK_TICKS * TICK_S  # the update period in wall time, before any clock


class OperatorClock:
    """Robot time from the robot clock; wall time since start until a clock arrives."""

    def __init__(self) -> None:
        self._started = time.monotonic()
        self._robot_t_s: float | None = None

    def on_robot_time(self, t_s: float) -> None:
        self._robot_t_s = t_s

    @property
    def robot_running(self) -> bool:
        return self._robot_t_s is not None

    def now_s(self) -> float:
        robot = self._robot_t_s
        return time.monotonic() - self._started if robot is None else robot


class OperatorNode:
    """Serves the effective gait: requests and overrides in, the gait out on every change."""

    def __init__(self, runtime: ServiceRuntime, core: OperatorCore | None = None) -> None:
        self.runtime = runtime
        self.core = core or OperatorCore()
        self.clock = OperatorClock()
        self._lock = threading.Lock()
        self._last_tick_s: float | None = None
        self._pending_override: GaitOverride | None = None  # applied at the next update
        keys = runtime.keys
        self._gait_pub = runtime.publisher(keys.gait, express=False)
        self._lockstep = LockstepParticipant(runtime)  # before the state handler can run
        runtime.subscribe(keys.gait_set, None, self._on_request)
        runtime.subscribe(keys.override, GaitOverride, self._on_override)
        runtime.subscribe(keys.clock, Clock, self._on_clock)
        self._queryable = runtime.session.declare_queryable(keys.gait, self._on_query)

    # ------------------------------------------------------------------ Zenoh threads
    def _on_request(self, payload: bytes, _key: str) -> None:
        with self._lock:
            self.core.apply_request(payload)

    def _on_override(self, override: GaitOverride, _key: str) -> None:
        with self._lock:  # its expiry counts from the update that applies it
            self._pending_override = override

    def _on_clock(self, clock: Clock, _key: str) -> None:
        with self._lock:
            self.clock.on_robot_time(float(clock.t))
            changed = self._tick()
        if changed is not None:  # published outside the lock: a congested link never holds it
            self._gait_pub.put(changed)
        self._lockstep.done_until_next_clock(clock.k)

    def _tick(self) -> GaitParams | None:
        """Apply a pending override, move the effective gait one step towards its target; the new
        gait if it changed. Called with the lock held."""
        t0 = time.perf_counter()
        now_s = self.clock.now_s()
        if self._pending_override is not None:
            self.core.apply_override(self._pending_override, now_s)
            self._pending_override = None
        # The first tick, and one on a clock that went back (a sim restarted), ramp nothing.
        dt_s = 0.0 if self._last_tick_s is None else max(0.0, now_s - self._last_tick_s)
        self._last_tick_s = now_s
        changed = self.core.tick(now_s, dt_s)
        self.runtime.timer.record(time.perf_counter() - t0)
        return self.core.gait if changed else None

    def _on_query(self, query: zenoh.Query) -> None:
        with self._lock:
            payload = encode(self.core.gait)
        query.reply(self.runtime.keys.gait, payload)

    # ------------------------------------------------------------------ loop thread
    def run(self) -> None:
        """Serve until stopped. A late joiner gets the effective gait with one query."""
        runtime = self.runtime
        runtime.mode = "serving"
        self._gait_pub.put(self.core.gait)
        runtime.ready()
        next_update = time.monotonic()
        try:
            while runtime.running:
                next_update += UPDATE_PERIOD_S
                runtime.stop_event.wait(max(0.0, next_update - time.monotonic()))
                changed = None
                with self._lock:
                    if not self.clock.robot_running:  # no robot yet: wall time
                        changed = self._tick()
                if changed is not None:
                    self._gait_pub.put(changed)
        finally:
            self._queryable.undeclare()
            self._lockstep.close()


def main(robot: str, planner_mode: str = "vae", model_path: Path | None = None,
         recipe: str = DEFAULT_RECIPE, deviations: Deviations = NO_DEVIATIONS) -> None:
    """Serve the gait of the planner ``planner_mode`` run with ``recipe`` and ``deviations``
    (its measured envelope bounds every request)."""
    envelope, warning = envelope_for(planner_mode, model_path, recipe, deviations)
    if warning:
        log.warning(warning)
    else:
        log.info("gait envelope: %s", envelope.source)
    with ServiceRuntime("operator", robot) as runtime:
        OperatorNode(runtime, OperatorCore(envelope=envelope)).run()
