"""The runtime's handler errors, over Zenoh: only the codec's MessageError is a rejection; any
other exception in a handler is a bug, reported as an internal error with its traceback."""

from __future__ import annotations

import subprocess
import sys
import threading
import time

from tests.helpers import blocking_publisher, client_session, loopback_system, wait_alive
from vaeloco.shared.keys import Keys
from vaeloco.shared.messages import Error, GaitParams, Stats, decode, encode

# A service whose gait handler rejects one request and has two bugs.
SERVICE = """
from vaeloco.shared.messages import GaitParams, MessageError
from vaeloco.shared.runtime import ServiceRuntime

def handler(gait, _key):
    if gait.swing_s > 0.5:
        raise MessageError("swing too long for this test")
    if gait.swing_s > 0.3:
        {}["missing"]  # a bug: KeyError
    if gait.swing_s > 0.2:
        raise ValueError("a bug that happens to be a ValueError")

with ServiceRuntime("operator", "anymal_b") as runtime:
    runtime.subscribe(runtime.keys.gait, GaitParams, handler)
    runtime.ready()
    runtime.wait()
"""


def test_a_handler_bug_is_an_internal_error_and_a_bad_request_a_rejection():
    keys = Keys("anymal_b")
    with loopback_system() as procs:
        session = client_session(procs.endpoint)
        lock = threading.Lock()
        errors: list[Error] = []
        stats: list[Stats] = []

        def on_error(sample) -> None:
            with lock:
                errors.append(decode(sample.payload.to_bytes(), Error))

        def on_stats(sample) -> None:
            with lock:
                stats.append(decode(sample.payload.to_bytes(), Stats))

        subs = [session.declare_subscriber(keys.error("operator"), on_error),
                session.declare_subscriber(keys.stats("operator"), on_stats)]
        procs.procs.append(subprocess.Popen([sys.executable, "-c", SERVICE], env=procs.env,
                                            start_new_session=True))
        wait_alive(session, keys.alive("operator"))
        time.sleep(0.5)
        for swing_s in (0.15, 0.55, 0.4, 0.25, 0.12):
            session.put(keys.gait, encode(GaitParams(swing_s=swing_s)))
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            with lock:
                if len(errors) >= 3 and stats and stats[-1].msgs_in >= 5:
                    break
            time.sleep(0.05)
        for sub in subs:
            sub.undeclare()
        session.close()
    with lock:
        reasons = [e.reason for e in errors]
        last = stats[-1]
    assert len(reasons) == 3, reasons
    assert reasons[0] == "swing too long for this test"
    for reason, bug in zip(reasons[1:], ("KeyError", "ValueError"), strict=True):
        assert reason.startswith("internal error: Traceback") and bug in reason, reason
        assert "in handler" in reason  # the traceback names the failing function
    assert last.msgs_in == 5 and last.msgs_rejected == 1  # only the MessageError is a rejection


def _runtime(endpoint: str):
    from vaeloco.shared.runtime import ServiceRuntime
    from vaeloco.shared.zenoh_settings import ZenohSettings

    return ServiceRuntime("planner", "anymal_b", ZenohSettings(mode="client", connect=(endpoint,),
                                                               listen=()),
                          install_signal_handlers=False)


def test_a_services_handlers_run_one_at_a_time_in_arrival_order_across_keys():
    """Messages sent alternately on two keys are handled in the order they were sent, all on
    one thread (what makes lockstep runs repeat: a gait request is never handled after the state
    that came after it)."""
    keys = Keys("anymal_b")
    with loopback_system() as procs:
        runtime = _runtime(procs.endpoint)
        handled: list[tuple[str, float]] = []
        threads: set[int] = set()

        def handler(gait, key) -> None:
            threads.add(threading.get_ident())
            handled.append((key, gait.swing_s))
            time.sleep(0.001)  # a handler that takes a while: later messages queue behind it

        runtime.subscribe(keys.gait, GaitParams, handler)
        runtime.subscribe(keys.gait_set, GaitParams, handler)
        session = client_session(procs.endpoint)
        time.sleep(1.0)  # the subscriptions known to the router
        sent = [(keys.gait if i % 2 == 0 else keys.gait_set, 0.1 + 0.001 * i) for i in range(200)]
        publishers = {key: blocking_publisher(session, key) for key in (keys.gait, keys.gait_set)}
        for key, swing_s in sent:
            publishers[key].put(encode(GaitParams(swing_s=swing_s)))
        deadline = time.monotonic() + 10.0
        while len(handled) < len(sent) and time.monotonic() < deadline:
            time.sleep(0.05)
        session.close()
        runtime.close()
    assert handled == sent
    assert len(threads) == 1


def test_follow_hands_the_latched_value_first_then_every_update():
    keys = Keys("anymal_b")
    with loopback_system() as procs:
        session = client_session(procs.endpoint)
        latched = session.declare_queryable(
            keys.gait, lambda query: query.reply(keys.gait, encode(GaitParams(swing_s=0.3))))
        time.sleep(1.0)
        runtime = _runtime(procs.endpoint)
        handled: list[float] = []
        runtime.follow(keys.gait, GaitParams, lambda gait, _key: handled.append(gait.swing_s))
        time.sleep(0.5)
        for swing_s in (0.2, 0.25):
            session.put(keys.gait, encode(GaitParams(swing_s=swing_s)))
        deadline = time.monotonic() + 10.0
        while len(handled) < 3 and time.monotonic() < deadline:
            time.sleep(0.05)
        runtime.close()
        latched.undeclare()
        session.close()
    assert handled == [0.3, 0.2, 0.25]


def test_close_while_a_handler_publishes_neither_fails_nor_hangs():
    """A service stopping while its handler puts on one of its publishers (the scenario when it
    is done, a lockstep participant's tick-done) closes cleanly: the publishers are undeclared only
    once no handler runs (otherwise Zenoh raises "Already borrowed" from the undeclare)."""
    keys = Keys("anymal_b")
    with loopback_system() as procs:
        session = client_session(procs.endpoint)
        flood = blocking_publisher(session, keys.gait)
        stop_flood = threading.Event()

        def flood_gait() -> None:
            payload = encode(GaitParams(swing_s=0.25))
            while not stop_flood.is_set():
                flood.put(payload)

        flooder = threading.Thread(target=flood_gait, daemon=True)
        flooder.start()
        handled = []
        try:
            for _ in range(15):
                runtime = _runtime(procs.endpoint)
                echo = runtime.publisher(keys.gait_set)

                def handler(gait, _key, echo=echo) -> None:
                    for _ in range(50):  # a handler that publishes for a while
                        echo.put(gait)
                    handled.append(1)

                runtime.subscribe(keys.gait, GaitParams, handler)
                deadline = time.monotonic() + 10.0
                count = len(handled)
                while len(handled) < count + 3 and time.monotonic() < deadline:
                    time.sleep(0.005)
                started = time.monotonic()
                runtime.close()  # raised RuntimeError("Already borrowed") before
                assert time.monotonic() - started < 5.0
        finally:
            stop_flood.set()
            flooder.join(timeout=5.0)
            session.close()
    assert len(handled) >= 45  # every round really had handlers publishing when it closed
