"""Zenoh adapter of the monitor: ``sim/state`` + ``operator/gait`` (+ ``sim/reset``) in;
``monitor/elbo``, ``monitor/event`` and ``monitor/override`` out.

Every state is used, in order (a FIFO, not latest-only: the ELBO compares a prediction with the
contiguous states that followed it). A state that goes back in time or repeats an older tick is
rejected on ``monitor/error``; the newest tick again is the sim's lockstep resend (it waits on
someone): judged once, acknowledged again. A gap in the ticks (lost samples, an overrun queue)
drops the history and the monitor re-arms after a fresh window. A monitor ``QUEUE_TICKS`` behind
starts over from the newest state (:class:`StateQueue`): one gap, one re-arm — dropping only
each new state while the queue stays full would cut the stream into many short gaps, each one a
whole window to refill. A ``sim/reset`` teleports the
robot, which is no disturbance: the history is dropped too. Each state is judged with the gait
in effect when it arrived. The robot never depends on the monitor: no controller waits for it,
so killing it only stops the ELBO stream and the cadence response. A responding monitor (its
override steers the gait) takes part in lockstep (``shared/lockstep.py``): its tick is done once
the state is judged and any override sent.
"""

from __future__ import annotations

import logging
import queue
import threading
import time

from vaeloco.services.monitor.core import MonitorConfig, MonitorCore
from vaeloco.shared.lockstep import LockstepParticipant
from vaeloco.shared.messages import GaitParams, MessageError, Reset, RobotState
from vaeloco.shared.runtime import ServiceRuntime

log = logging.getLogger("vaeloco.monitor")
QUEUE_TICKS = 800  # 2 s of states; a monitor this far behind drops them and starts over
_RESET = object()


class StateQueue:
    """A FIFO of the states to judge that, when full, drops everything queued and starts over
    from the new item (a reset marker among the dropped is kept: it must still reach the core)."""

    def __init__(self, capacity: int = QUEUE_TICKS) -> None:
        self._items: queue.Queue = queue.Queue(maxsize=capacity)

    def put(self, item: object) -> int:
        """Queue ``item``; the number of states dropped to make room (0 but when full)."""
        try:
            self._items.put_nowait(item)
            return 0
        except queue.Full:
            dropped, reset = 0, False
            while True:
                try:
                    old = self._items.get_nowait()
                except queue.Empty:
                    break
                if old is _RESET:
                    reset = True
                else:
                    dropped += 1
            if reset and item is not _RESET:
                self._items.put_nowait(_RESET)
            self._items.put_nowait(item)
            return dropped

    def get(self, timeout_s: float) -> object:
        """The oldest item; raises ``queue.Empty`` after ``timeout_s``."""
        return self._items.get(timeout=timeout_s)


class MonitorNode:
    """Scores every state in order; publishes ELBO samples, events and the override."""

    def __init__(self, runtime: ServiceRuntime, core: MonitorCore) -> None:
        self.runtime = runtime
        self.core = core
        keys = runtime.keys
        self._states = StateQueue()
        self._lock = threading.Lock()
        self._gait = GaitParams()
        self._last_k = -1
        self._handled_k = -1  # the newest tick judged (loop thread)
        self._dropped = 0
        self._elbo_pub = runtime.publisher(keys.elbo, express=True)  # every sample: a whole log
        self._event_pub = runtime.publisher(keys.event, express=False)
        self._override_pub = runtime.publisher(keys.override, express=True)
        self._lockstep = LockstepParticipant(runtime) if core.config.respond else None
        runtime.subscribe(keys.state, RobotState, self._on_state)
        runtime.subscribe(keys.reset, Reset, self._on_reset)
        runtime.follow(keys.gait, GaitParams, self._on_gait)

    # ------------------------------------------------------------------ Zenoh threads
    def _on_state(self, state: RobotState, _key: str) -> None:
        with self._lock:
            resent = state.k == self._last_k
            acknowledge_again = resent and self._handled_k == state.k
            if not resent and state.k < self._last_k:
                raise MessageError(f"state for tick {state.k} after tick {self._last_k} "
                                   "(repeated or out of order)")
            if not resent:
                self._last_k = state.k
            gait = self._gait
        if resent:  # acknowledged outside the lock: a congested link never holds it
            if acknowledge_again:
                self._tick_done(state.k)  # our tick may be what was lost
            return
        self._enqueue((state, gait))

    def _on_gait(self, gait: GaitParams, _key: str) -> None:
        with self._lock:
            self._gait = gait

    def _on_reset(self, _msg: Reset, _key: str) -> None:
        with self._lock:
            self._last_k = self._handled_k = -1  # a reset may restart the tick count
        self._enqueue(_RESET)

    def _enqueue(self, item: object) -> None:
        dropped = self._states.put(item)
        if dropped:
            with self._lock:
                self._dropped += dropped

    # ------------------------------------------------------------------ loop thread
    def run(self) -> None:
        """Serve until stopped."""
        runtime, core, keys = self.runtime, self.core, self.runtime.keys
        runtime.mode = "respond" if core.config.respond else "detect"
        log.info("monitor: threshold %.3f (%s), %s", core.threshold, core.threshold_source,
                 runtime.mode)
        runtime.ready()
        while runtime.running:
            try:
                item = self._states.get(timeout_s=0.1)
            except queue.Empty:
                continue
            if item is _RESET:
                core.reset()
                continue
            t0 = time.perf_counter()
            state, gait = item
            try:
                out = core.step(state, gait)
            except ValueError as exc:
                runtime.reject(keys.state, str(exc))
                self._tick_done(state.k)
                with self._lock:
                    self._handled_k = state.k
                continue
            if out.elbo is not None:
                self._elbo_pub.put(out.elbo)
            if out.event is not None:
                self._event_pub.put(out.event)
                log.info("disturbance %s at tick %d (ELBO %.1f)", out.event.kind, out.event.k,
                         out.event.elbo)
            if out.override is not None:
                self._override_pub.put(out.override)
            self._tick_done(state.k)
            with self._lock:
                self._handled_k = state.k
                dropped, self._dropped = self._dropped, 0
            if dropped:
                runtime.report_error(keys.state, f"monitor behind: {dropped} states dropped")
            runtime.timer.record(time.perf_counter() - t0)
        if self._lockstep is not None:
            self._lockstep.close()

    def _tick_done(self, k: int) -> None:
        if self._lockstep is not None:
            self._lockstep.done(k)


def main(robot: str, config: MonitorConfig | None = None) -> None:
    core = MonitorCore(config or MonitorConfig(), robot)
    with ServiceRuntime("monitor", robot) as runtime:
        MonitorNode(runtime, core).run()
