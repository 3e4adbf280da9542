"""The runtime's handler errors, over Zenoh: only the codec's MessageError is a rejection; any
other exception in a handler is a bug, reported as an internal error with its traceback."""

from __future__ import annotations

import subprocess
import sys
import threading
import time

from tests.helpers import client_session, loopback_system, wait_alive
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
