"""The monitor as its own process over Zenoh on loopback: bad input is rejected on its error key
and it keeps working; killing it never stops the walking robot, and a restarted monitor resumes.

The walking system runs in lockstep (sim, WBC, expert planner, operator: separate processes); the
monitor does not know who planned.
"""

from __future__ import annotations

import signal
import threading
import time

import numpy as np

from tests.helpers import (
    bad_payloads,
    blocking_publisher,
    client_session,
    loopback_system,
    wait_alive,
)
from vaeloco.services.sim.core import SimCore
from vaeloco.shared.keys import Keys
from vaeloco.shared.messages import Elbo, Error, GaitParams, RobotState, decode, encode

KEYS = Keys("anymal_b")


class Collector:
    """Decoded messages of some keys, in arrival order."""

    def __init__(self, session, keys_and_types) -> None:
        self.lock = threading.Lock()
        self.items: dict[str, list] = {key: [] for key, _ in keys_and_types}
        self.subs = [session.declare_subscriber(key, self._handler(key, cls))
                     for key, cls in keys_and_types]

    def _handler(self, key, cls):
        def on_sample(sample):
            msg = decode(sample.payload.to_bytes(), cls)
            with self.lock:
                self.items[key].append(msg)
        return on_sample

    def get(self, key: str) -> list:
        with self.lock:
            return list(self.items[key])

    def close(self) -> None:
        for sub in self.subs:
            sub.undeclare()


def wait_until(predicate, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return False


def test_bad_input_is_rejected_on_the_error_key_and_the_monitor_keeps_working():
    with loopback_system() as procs:
        session = client_session(procs.endpoint)
        seen = Collector(session, [(KEYS.error("monitor"), Error), (KEYS.elbo, Elbo)])
        monitor = procs.start("run", "monitor")
        wait_alive(session, KEYS.alive("monitor"))
        state_pub = blocking_publisher(session, KEYS.state)
        gait_pub = blocking_publisher(session, KEYS.gait)
        bad_states = bad_payloads(RobotState)
        bad_gaits = bad_payloads(GaitParams)
        for payload in bad_states:
            state_pub.put(payload)
        for payload in bad_gaits:
            gait_pub.put(payload)
        sim = SimCore()  # valid states: the robot standing in freeze
        states = [sim.state] + [sim.step()[0] for _ in range(260)]
        for state in states[:240]:
            state_pub.put(encode(state))
            time.sleep(0.001)
        state_pub.put(encode(states[100]))  # a repeated, old tick
        for state in states[240:]:
            state_pub.put(encode(state))
            time.sleep(0.001)
        state_pub.put(encode(states[-1]))  # the newest tick again: a lockstep resend, no error
        expected = len(bad_states) + len(bad_gaits) + 1
        assert wait_until(lambda: len(seen.get(KEYS.error("monitor"))) >= expected, 20.0), \
            f"{len(seen.get(KEYS.error('monitor')))} errors of {expected}"
        assert wait_until(lambda: seen.get(KEYS.elbo) and seen.get(KEYS.elbo)[-1].k >= 259,
                          20.0)
        errors = seen.get(KEYS.error("monitor"))
        elbos = seen.get(KEYS.elbo)
        seen.close()
        session.close()
        assert monitor.poll() is None  # still running
    assert any("after tick" in e.reason for e in errors)
    assert len(errors) == expected, [e.reason for e in errors]
    assert {e.key for e in errors} == {KEYS.state, KEYS.gait}
    # ELBO k = the newest state used: the first window ends at tick 158, known at 177, then
    # one sample every 2 ticks; the bad inputs did not disturb the stream.
    ks = [e.k for e in elbos]
    assert ks[0] == 177 and ks == list(range(177, ks[-1] + 1, 2)) and ks[-1] >= 259
    assert all(np.isfinite(e.elbo) and e.elbo == e.kl + e.recon for e in elbos)


def test_killing_the_monitor_never_stops_the_robot_and_a_restart_resumes():
    robot = "anymal_b"
    with loopback_system() as procs:
        session = client_session(procs.endpoint)
        seen = Collector(session, [(KEYS.state, RobotState), (KEYS.elbo, Elbo)])
        procs.start("run", "operator", "--robot", robot)
        procs.start("run", "wbc", "--robot", robot, "--lockstep")
        procs.start("run", "planner", "--robot", robot, "--planner-mode", "expert")
        monitor = procs.start("run", "monitor", "--robot", robot)
        for service in ("operator", "wbc", "planner", "monitor"):
            wait_alive(session, KEYS.alive(service))
        sim = procs.start("run", "sim", "--robot", robot, "--lockstep")  # until stopped

        def tick() -> int:
            states = seen.get(KEYS.state)
            return states[-1].k if states else -1

        assert wait_until(lambda: tick() > 3.0 * 400, 120.0)
        assert seen.get(KEYS.elbo), "the monitor produced nothing before it was killed"
        monitor.send_signal(signal.SIGKILL)
        monitor.wait(timeout=10)
        killed_k = tick()
        assert wait_until(lambda: tick() > killed_k + 0.5 * 400, 120.0)
        restarted_k = tick()
        procs.start("run", "monitor", "--robot", robot)
        wait_alive(session, KEYS.alive("monitor"))
        alive_k = tick()
        assert wait_until(lambda: tick() > alive_k + 1.5 * 400, 120.0)
        assert sim.poll() is None
        sim.send_signal(signal.SIGTERM)
        assert sim.wait(timeout=30) == 0
        time.sleep(0.3)
        states = seen.get(KEYS.state)
        elbos = seen.get(KEYS.elbo)
        seen.close()
        session.close()
    ks = [s.k for s in states]
    # No state lost, none out of order; a state the lockstep sim sent again while waiting for a
    # slow participant (start-up on a loaded machine) arrives twice, back to back.
    steps = np.diff(ks)
    assert np.isin(steps, (0, 1)).all(), "a state lost or out of order"
    assert (steps == 0).sum() < 10, "more states sent again than a start-up would"
    assert ks[-1] > alive_k + 1.5 * 400
    # Walked on after the kill: trotting (two feet in the air at times), never fell.
    after = [s for s in states if s.k > killed_k]
    assert min(s.base_pos_world[2] for s in after) > 0.35
    assert sum(s.contact.sum() == 2 for s in after) > 0.2 * len(after)
    # No ELBO while dead (up to the kill tick plus what was in flight); ELBO again after restart.
    elbo_ks = np.array([e.k for e in elbos])
    dead = (elbo_ks > killed_k + 40) & (elbo_ks <= restarted_k)
    assert not dead.any()
    assert (elbo_ks > alive_k).sum() > 100
