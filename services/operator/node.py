"""Zenoh adapter of the operator: ``operator/gait/set`` and ``monitor/override`` in,
``operator/gait`` out (on every change, and to queries: ``vaeloco gait get``)."""

from __future__ import annotations

import threading
import time

import zenoh

from vaeloco.services.operator.core import OperatorCore
from vaeloco.shared.messages import GaitOverride, encode
from vaeloco.shared.runtime import ServiceRuntime

TICK_S = 0.02  # 50 Hz: how often the effective gait moves towards its target


def run_operator(runtime: ServiceRuntime, core: OperatorCore | None = None) -> None:
    """Serve until stopped. A late joiner gets the effective gait with one query."""
    core = core or OperatorCore()
    keys = runtime.keys
    gait_pub = runtime.publisher(keys.gait, express=False)
    lock = threading.Lock()
    started = time.monotonic()

    def on_request(payload: bytes, _key: str) -> None:
        with lock:
            core.apply_request(payload)

    def on_override(override: GaitOverride, _key: str) -> None:
        with lock:
            core.apply_override(override, time.monotonic() - started)

    def on_query(query: zenoh.Query) -> None:
        with lock:
            payload = encode(core.gait)
        query.reply(keys.gait, payload)

    runtime.subscribe(keys.gait_set, None, on_request)
    runtime.subscribe(keys.override, GaitOverride, on_override)
    queryable = runtime.session.declare_queryable(keys.gait, on_query)
    runtime.mode = "serving"
    gait_pub.put(core.gait)
    runtime.ready()
    next_tick = time.monotonic()
    try:
        while runtime.running:
            next_tick += TICK_S
            runtime.stop_event.wait(max(0.0, next_tick - time.monotonic()))
            t0 = time.perf_counter()
            with lock:
                changed = core.tick(time.monotonic() - started, TICK_S)
                gait = core.gait
            if changed:
                gait_pub.put(gait)
            runtime.timer.record(time.perf_counter() - t0)
    finally:
        queryable.undeclare()


def main(robot: str) -> None:
    with ServiceRuntime("operator", robot) as runtime:
        run_operator(runtime)
