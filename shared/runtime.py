"""The service runtime every Zenoh adapter uses.

It owns the session and gives each service the same behaviour: a liveliness token
``<service>/alive`` (declared by :meth:`ServiceRuntime.ready` once the service listens), a 1 Hz
``<service>/stats`` heartbeat (loop p50/p99/max, deadline misses, messages in/out/rejected), an
``<service>/error`` key on which every rejected message is explained, a scheduling class (the
control loop runs SCHED_FIFO where allowed, the recorder in the background), and a clean shutdown
on SIGINT and SIGTERM.

All of a service's subscription handlers run one at a time, in the order their messages arrived
from the network: the session has one network thread (:data:`~shared.zenoh_settings.LEAN_RUNTIME`;
zenoh's default pools would let a message on one key overtake an earlier one on another: a gait
request the state sent after it, a push the scenario's lockstep tick), and the handlers run on it,
under one lock. No hand-over to a Python thread of our own: at 400 Hz each hand-over is a thread
woken from sleep, ≈ 40 µs of CPU here (``python -m bench.message_cost``). Handlers must be quick
and never wait for another message (that message would come on the thread the handler holds).

Subscriptions decode and validate with :mod:`shared.messages`; a payload that fails is counted,
logged and explained on the error key, and the handler never sees it. A handler may itself raise
:class:`~shared.messages.MessageError` to reject a well-formed but unacceptable request the same
way. Any other exception in a handler is a bug, not a rejection: it is logged and reported on the
error key as an internal error with its traceback, and the subscriber goes on.
"""

from __future__ import annotations

import collections
import gc
import logging
import os
import signal
import struct
import threading
import time
import traceback
from collections.abc import Callable
from typing import Any

import numpy as np
import zenoh

from vaeloco.shared.blas import set_blas_threads
from vaeloco.shared.keys import Keys
from vaeloco.shared.messages import Error, M, Message, MessageError, Stats, decode, encode
from vaeloco.shared.zenoh_settings import LEAN_RUNTIME, ZENOH_RUNTIME_ENV, ZenohSettings

log = logging.getLogger("vaeloco")

STATS_PERIOD_S = 1.0


class LoopTimer:
    """Loop durations over the last stats window, and deadline misses since start."""

    def __init__(self, window: int = 4000) -> None:
        self._durations_s: collections.deque[float] = collections.deque(maxlen=window)
        self._lock = threading.Lock()
        self.deadline_misses = 0

    def record(self, duration_s: float) -> None:
        with self._lock:
            self._durations_s.append(duration_s)

    def miss(self, count: int = 1) -> None:
        with self._lock:
            self.deadline_misses += count

    def take(self) -> tuple[float, float, float]:
        """(p50, p99, max) in ms of the durations recorded since the last call; zeros if none."""
        with self._lock:
            values = np.fromiter(self._durations_s, dtype=float)
            self._durations_s.clear()
        if values.size == 0:
            return 0.0, 0.0, 0.0
        p50, p99 = np.percentile(values, [50, 99])
        return 1e3 * float(p50), 1e3 * float(p99), 1e3 * float(values.max())


class Counters:
    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.msgs_in = 0
        self.msgs_out = 0
        self.msgs_rejected = 0

    def add(self, name: str, n: int = 1) -> None:
        with self._lock:
            setattr(self, name, getattr(self, name) + n)


REALTIME_PRIORITY = 50  # SCHED_FIFO priority of a control-loop service without its own below
# Ours: the critical path of a tick is sim -> WBC -> sim (the WBC tracks the newest plan it has,
# so the planner is off it in real time): the sim (the clock) preempts the WBC, the WBC the
# planner, and all three preempt every normal process. The recorder's spool (≈ 10 µs a message)
# runs below them and above everything else, so a busy machine cannot make a SIGKILL lose more
# than its flush period; its log form is a normal background process. Tried: the planner in the
# normal class at nice -20 (no real-time throttling possible with less real-time load), but it
# then planned only 67-69 % of the ticks, state -> plan p99 20-64 ms (BENCHMARKS.md, "The lean
# loop").
REALTIME_PRIORITIES = {"sim": 60, "wbc": 55, "planner": 50, "recorder": 20}
BACKGROUND_NICE = 10  # background work (the log form, the live view) yields the CPU to the loop


def freeze_startup_heap() -> None:
    """Collect the start-up garbage once, then move every live object to the collector's
    permanent generation (``gc.freeze``): later collections traverse only what the loop makes."""
    gc.collect()
    gc.freeze()


def set_scheduling(priority: str, realtime_priority: int = REALTIME_PRIORITY) -> str:
    """Give this process (and every thread it starts later) a scheduling class.

    ``"realtime"``: SCHED_FIFO at ``realtime_priority``, as a robot's control loop runs (needs
    CAP_SYS_NICE; falls back to normal with a log line). ``"background"``: nice +10.
    ``"normal"``: unchanged. Call it before the Zenoh session opens, so Zenoh's own threads
    inherit it. Returns what was applied.
    """
    if priority == "realtime":
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(realtime_priority))
            return "realtime"
        except (AttributeError, PermissionError, OSError) as exc:
            log.info("no real-time scheduling (%s): running at normal priority", exc)
            return "normal"
    if priority == "background":
        os.nice(BACKGROUND_NICE)
        return "background"
    return "normal"


class ServiceRuntime:
    """A service's Zenoh session, heartbeat, error reporting and shutdown signal."""

    def __init__(self, service: str, robot: str, settings: ZenohSettings | None = None,
                 install_signal_handlers: bool = True, priority: str = "normal") -> None:
        self.service = service
        self.scheduling = set_scheduling(priority,
                                         REALTIME_PRIORITIES.get(service, REALTIME_PRIORITY))
        set_blas_threads(1)  # batch-1 linear algebra: no BLAS worker spinning beside the loop
        self.keys = Keys(robot)
        self.settings = settings or ZenohSettings.from_env()
        self.stop_event = threading.Event()
        self.timer = LoopTimer()
        self.counters = Counters()
        self.mode = ""  # a short word the service sets to say what it is doing (in stats)
        self._started_s = time.monotonic()
        self._error_seq = 0
        self._stats_seq = 0
        self._publish_lock = threading.Lock()
        if install_signal_handlers:
            signal.signal(signal.SIGINT, self._on_signal)
            signal.signal(signal.SIGTERM, self._on_signal)
        # Zenoh's thread pools are made when the first session opens: one network thread from
        # here on (the handlers' order, above), unless the environment chose another layout.
        if not os.environ.get(ZENOH_RUNTIME_ENV):
            os.environ[ZENOH_RUNTIME_ENV] = LEAN_RUNTIME
        self.session = zenoh.open(self.settings.to_config())
        self._publishers: list[zenoh.Publisher] = []
        self._subscribers: list[zenoh.Subscriber] = []
        # One handler at a time (re-entrant: a handler's own put may deliver to this session)
        self._handler_lock = threading.RLock()
        self._error_pub = self.publisher(self.keys.error(service), express=False, count=False)
        self._stats_pub = self.publisher(self.keys.stats(service), express=False, count=False)
        self._token: zenoh.LivelinessToken | None = None
        self._stats_thread = threading.Thread(target=self._stats_loop, name="stats", daemon=True)
        self._stats_thread.start()
        log.info("%s up for %s (zenoh %s, connect %s)", service, robot, self.settings.mode,
                 ",".join(self.settings.connect))

    def ready(self) -> None:
        """Declare the liveliness token: call once the service's subscriptions are in place, so
        that whoever waits for the token (the launcher, a test) can rely on being heard.

        The start-up heap (the models, the robot, Zenoh, torch: ~265k objects in the planner)
        is frozen out of the cyclic garbage collector first: a full collection over it takes
        ~100 ms, 40 ticks of the control loop, and none of it is garbage."""
        if self._token is None:
            freeze_startup_heap()
            self._token = self.session.liveliness().declare_token(self.keys.alive(self.service))

    # ----------------------------------------------------------------------------------------
    def _on_signal(self, signum: int, _frame: Any) -> None:
        log.info("%s: signal %d, shutting down", self.service, signum)
        self.stop_event.set()

    @property
    def running(self) -> bool:
        return not self.stop_event.is_set()

    def publisher(self, key: str, express: bool = True, drop: bool = False,
                  count: bool = True) -> Publisher:
        """A message publisher; ``express`` sends at once, ``drop`` sheds load when congested."""
        congestion = zenoh.CongestionControl.DROP if drop else zenoh.CongestionControl.BLOCK
        pub = self.session.declare_publisher(key, express=express, congestion_control=congestion)
        self._publishers.append(pub)
        return Publisher(pub, self.counters if count else None)

    def subscribe(self, key: str, cls: type[Message] | None,
                  handler: Callable[[Any, str], None]) -> Callable[[bytes, str], None]:
        """Call ``handler(message, key)`` for every valid message on ``key``, on the network
        thread, one at a time and in arrival order with the service's other subscriptions
        (module docstring).

        With ``cls=None`` the handler gets the raw payload bytes instead and validates itself.
        Returns what is called with a payload (decode, validate, handle).
        """

        def handle(payload: bytes, key_str: str) -> None:
            self.counters.add("msgs_in")
            try:
                handler(payload if cls is None else decode(payload, cls), key_str)
            except MessageError as exc:
                self.reject(key_str, str(exc))
            except Exception:  # a bug in a handler must not kill the subscriber
                log.exception("%s: handler for %s failed", self.service, key_str)
                self.report_error(key_str, f"internal error: {traceback.format_exc()}")

        def on_sample(sample: zenoh.Sample) -> None:  # on the network thread
            with self._handler_lock:
                if self.stop_event.is_set():  # shutting down: the publishers may be gone
                    return
                handle(sample.payload.to_bytes(), str(sample.key_expr))

        self._subscribers.append(self.session.declare_subscriber(
            key, zenoh.handlers.Callback(on_sample, indirect=False)))
        return handle

    def follow(self, key: str, cls: type[M], handler: Callable[[M, str], None],
               timeout_s: float = 1.0) -> None:
        """:meth:`subscribe` to a latched value (the operator's gait): the handler first gets
        its current value from the queryable on ``key``, if one answers within ``timeout_s``
        (one at a time with the other handlers), then every update."""
        handle = self.subscribe(key, cls, handler)
        for reply in self.session.get(key, timeout=timeout_s):
            if reply.ok is not None:
                with self._handler_lock:
                    handle(reply.ok.payload.to_bytes(), key)
                break

    def query(self, key: str, cls: type[M], timeout_s: float = 1.0) -> M | None:
        """The first valid reply of a queryable (a latched value, e.g. the operator's gait), or
        None if none answers within ``timeout_s``; an invalid reply is rejected on ``error``."""
        for reply in self.session.get(key, timeout=timeout_s):
            if reply.ok is not None:
                try:
                    return decode(reply.ok.payload.to_bytes(), cls)
                except MessageError as exc:
                    self.reject(key, str(exc))
        return None

    def reject(self, key: str, reason: str) -> None:
        """Count a rejected message and explain it on the error key."""
        self.counters.add("msgs_rejected")
        self.report_error(key, reason)

    def report_error(self, key: str, reason: str) -> None:
        """Publish and log an error about ``key`` (also used for faults that are not rejections)."""
        log.warning("%s: %s: %s", self.service, key, reason)
        with self._publish_lock:
            self._error_seq += 1
            seq = self._error_seq
        self._error_pub.put(Error(service=self.service, seq=seq, key=key, reason=reason[:2000]))

    def stats(self) -> Stats:
        p50, p99, pmax = self.timer.take()
        self._stats_seq += 1
        return Stats(service=self.service, seq=self._stats_seq,
                     uptime_s=time.monotonic() - self._started_s, loop_p50_ms=p50,
                     loop_p99_ms=p99, loop_max_ms=pmax, deadline_misses=self.timer.deadline_misses,
                     msgs_in=self.counters.msgs_in, msgs_out=self.counters.msgs_out,
                     msgs_rejected=self.counters.msgs_rejected, mode=self.mode)

    def _stats_loop(self) -> None:
        while not self.stop_event.wait(STATS_PERIOD_S):
            try:
                self._stats_pub.put(self.stats())
            except zenoh.ZError:  # session closing
                return

    def wait(self) -> None:
        """Block until SIGINT/SIGTERM (for services that only react to messages)."""
        while not self.stop_event.wait(0.2):
            pass

    def close(self) -> None:
        """Stop handling, undeclare everything, close the session.

        The publishers go only once no handler runs (a handler's put on a publisher being
        undeclared fails in Zenoh with "Already borrowed"): handlers that start after
        ``stop_event`` return at once, and the one running, if any, is waited for (2 s at most)."""
        self.stop_event.set()
        self._stats_thread.join(timeout=2.0)
        try:
            if self._token is not None:
                self._token.undeclare()
            for subscriber in reversed(self._subscribers):
                subscriber.undeclare()
        except zenoh.ZError:
            pass
        idle = self._handler_lock.acquire(timeout=2.0)
        try:
            for publisher in reversed(self._publishers):
                publisher.undeclare()
        except zenoh.ZError:
            pass
        finally:
            if idle:
                self._handler_lock.release()
        self.session.close()
        log.info("%s down", self.service)

    def __enter__(self) -> ServiceRuntime:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Publisher:
    """A Zenoh publisher that encodes messages, stamps their send time and counts them.

    Every sample carries its send time (int64 ns since the epoch) as an 8-byte attachment, so
    any subscriber on the same clock can measure one-way latency with :func:`send_time_ns`.
    """

    def __init__(self, pub: zenoh.Publisher, counters: Counters | None) -> None:
        self._pub = pub
        self._counters = counters

    def put(self, msg: Message) -> None:
        self.put_bytes(encode(msg))

    def wait_for_subscribers(self, timeout_s: float) -> bool:
        """Block until Zenoh routes this key to at least one subscriber (False on timeout), so
        that the first samples of a stream are not sent before the network knows who listens."""
        deadline = time.monotonic() + timeout_s
        while not self._pub.matching_status.matching:
            if time.monotonic() > deadline:
                return False
            time.sleep(0.01)
        return True

    def put_bytes(self, payload: bytes) -> None:
        self._pub.put(payload, attachment=_SEND_TIME.pack(time.time_ns()))
        if self._counters is not None:
            self._counters.add("msgs_out")

    def undeclare(self) -> None:
        self._pub.undeclare()


_SEND_TIME = struct.Struct("<q")


def send_time_ns(sample: zenoh.Sample) -> int | None:
    """The send time a vaeloco publisher attached to ``sample`` (ns since the epoch), if any."""
    attachment = sample.attachment
    if attachment is None:
        return None
    raw = attachment.to_bytes()
    return _SEND_TIME.unpack(raw)[0] if len(raw) == _SEND_TIME.size else None


def configure_logging(level: str = "INFO") -> None:
    logging.basicConfig(level=level, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
