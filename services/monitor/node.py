"""Zenoh adapter of the monitor: ``sim/state`` + ``operator/gait`` (+ ``sim/reset``) in;
``monitor/elbo``, ``monitor/event`` and ``monitor/override`` out.

Every state is used, in order (a FIFO, not latest-only: the ELBO compares a prediction with the
contiguous states that followed it). A state that goes back in time or repeats a tick is rejected
on ``monitor/error``; a gap in the ticks (lost samples, an overrun queue) drops the history and
the monitor re-arms after a fresh window. A ``sim/reset`` teleports the robot, which is no
disturbance: the history is dropped too. The robot never depends on the monitor: no controller
waits for it, so killing it only stops the ELBO stream and the cadence response.
"""

from __future__ import annotations

import logging
import queue
import threading
import time

from vaeloco.services.monitor.core import MonitorConfig, MonitorCore
from vaeloco.shared.messages import GaitParams, MessageError, Reset, RobotState
from vaeloco.shared.runtime import ServiceRuntime

log = logging.getLogger("vaeloco.monitor")
QUEUE_TICKS = 800  # 2 s of states; a monitor this far behind drops them and starts over
_RESET = object()


def run_monitor(runtime: ServiceRuntime, core: MonitorCore) -> None:
    """Serve until stopped."""
    keys = runtime.keys
    states: queue.Queue = queue.Queue(maxsize=QUEUE_TICKS)
    lock = threading.Lock()
    gait = [GaitParams()]
    last_k = [-1]
    dropped = [0]

    def on_state(state: RobotState, _key: str) -> None:
        with lock:
            if state.k <= last_k[0]:
                raise MessageError(f"state for tick {state.k} after tick {last_k[0]} "
                                 "(repeated or out of order)")
            last_k[0] = state.k
        try:
            states.put_nowait(state)
        except queue.Full:
            dropped[0] += 1

    def on_gait(new: GaitParams, _key: str) -> None:
        with lock:
            gait[0] = new

    def on_reset(_msg: Reset, _key: str) -> None:
        with lock:
            last_k[0] = -1  # a reset may restart the tick count
        try:
            states.put_nowait(_RESET)
        except queue.Full:  # the history is dropped anyway at the gap this overrun makes
            dropped[0] += 1

    elbo_pub = runtime.publisher(keys.elbo, express=True, drop=True)
    event_pub = runtime.publisher(keys.event, express=False)
    override_pub = runtime.publisher(keys.override, express=True)
    runtime.subscribe(keys.state, RobotState, on_state)
    runtime.subscribe(keys.gait, GaitParams, on_gait)
    runtime.subscribe(keys.reset, Reset, on_reset)
    initial = runtime.query(runtime.keys.gait, GaitParams)
    if initial is not None:
        on_gait(initial, keys.gait)
    runtime.mode = "respond" if core.config.respond else "detect"
    log.info("monitor: threshold %.3f (%s), %s", core.threshold, core.threshold_source,
             runtime.mode)
    runtime.ready()
    while runtime.running:
        try:
            item = states.get(timeout=0.1)
        except queue.Empty:
            continue
        if item is _RESET:
            core.reset()
            continue
        t0 = time.perf_counter()
        with lock:
            current_gait = gait[0]
        try:
            out = core.step(item, current_gait)
        except ValueError as exc:
            runtime.reject(keys.state, str(exc))
            continue
        if out.elbo is not None:
            elbo_pub.put(out.elbo)
        if out.event is not None:
            event_pub.put(out.event)
            log.info("disturbance %s at tick %d (ELBO %.1f)", out.event.kind, out.event.k,
                     out.event.elbo)
        if out.override is not None:
            override_pub.put(out.override)
        if dropped[0]:
            runtime.report_error(keys.state, f"monitor behind: {dropped[0]} states dropped")
            dropped[0] = 0
        runtime.timer.record(time.perf_counter() - t0)


def main(robot: str, config: MonitorConfig | None = None) -> None:
    core = MonitorCore(config or MonitorConfig(), robot)
    with ServiceRuntime("monitor", robot) as runtime:
        run_monitor(runtime, core)
