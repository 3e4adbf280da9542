"""Zenoh adapter of the operator: ``operator/gait/set``, ``monitor/override`` and ``sim/state``
in, ``operator/gait`` out (on every change, and to queries: ``vaeloco gait get``).

The operator runs on robot time, the ``t`` of the newest ``sim/state``, as the scenario and the
monitor do: its rate limits ramp per second of robot time and the monitor's override expires
after its ``expiry_s`` of robot time, in real time and in lockstep alike. Before the first state
(no robot up yet) it runs on wall time, so a gait can be set and read without a sim.
"""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path

import zenoh

from vaeloco.services.operator.core import OperatorCore
from vaeloco.services.operator.envelope import envelope_for
from vaeloco.shared.messages import GaitOverride, RobotState, encode
from vaeloco.shared.runtime import ServiceRuntime

log = logging.getLogger("vaeloco.operator")

UPDATE_PERIOD_S = 0.02  # 50 Hz (wall time): how often the effective gait moves to its target


class OperatorClock:
    """Robot time from the state stream; wall time since start until a state arrives."""

    def __init__(self) -> None:
        self._started = time.monotonic()
        self._robot_t_s: float | None = None

    def on_state(self, t_s: float) -> None:
        self._robot_t_s = t_s

    def now_s(self) -> float:
        robot = self._robot_t_s
        return time.monotonic() - self._started if robot is None else robot


def run_operator(runtime: ServiceRuntime, core: OperatorCore | None = None) -> None:
    """Serve until stopped. A late joiner gets the effective gait with one query."""
    core = core or OperatorCore()
    keys = runtime.keys
    gait_pub = runtime.publisher(keys.gait, express=False)
    lock = threading.Lock()
    clock = OperatorClock()

    def on_request(payload: bytes, _key: str) -> None:
        with lock:
            core.apply_request(payload)

    def on_override(override: GaitOverride, _key: str) -> None:
        with lock:
            core.apply_override(override, clock.now_s())

    def on_state(state: RobotState, _key: str) -> None:
        with lock:
            clock.on_state(float(state.t))

    def on_query(query: zenoh.Query) -> None:
        with lock:
            payload = encode(core.gait)
        query.reply(keys.gait, payload)

    runtime.subscribe(keys.gait_set, None, on_request)
    runtime.subscribe(keys.override, GaitOverride, on_override)
    runtime.subscribe(keys.state, RobotState, on_state)
    queryable = runtime.session.declare_queryable(keys.gait, on_query)
    runtime.mode = "serving"
    gait_pub.put(core.gait)
    runtime.ready()
    next_update = time.monotonic()
    with lock:
        last_s = clock.now_s()
    try:
        while runtime.running:
            next_update += UPDATE_PERIOD_S
            runtime.stop_event.wait(max(0.0, next_update - time.monotonic()))
            t0 = time.perf_counter()
            with lock:
                now_s = clock.now_s()
                # A sim that started after the operator: robot time replaces wall time.
                dt_s = max(0.0, now_s - last_s)
                last_s = now_s
                changed = core.tick(now_s, dt_s)
                gait = core.gait
            if changed:
                gait_pub.put(gait)
            runtime.timer.record(time.perf_counter() - t0)
    finally:
        queryable.undeclare()


def main(robot: str, planner_mode: str = "vae", model_path: Path | None = None,
         recipe: str = "quadrature") -> None:
    """Serve the gait of the planner ``planner_mode`` (its envelope bounds every request)."""
    envelope, warning = envelope_for(planner_mode, model_path, recipe)
    if warning:
        log.warning(warning)
    else:
        log.info("gait envelope: %s", envelope.source)
    with ServiceRuntime("operator", robot) as runtime:
        run_operator(runtime, OperatorCore(envelope=envelope))
