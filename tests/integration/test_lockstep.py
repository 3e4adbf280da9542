"""Lockstep over Zenoh: the sim waits for command k before stepping, so runs repeat exactly."""

import threading
import time

import numpy as np

from tests.helpers import client_session, loopback_system
from vaeloco.shared.keys import Keys
from vaeloco.shared.messages import JointCommand, RobotState, decode, encode
from vaeloco.shared.robots import get_robot

TICKS = 600
SLOW_TICK = 200  # the controller takes 0.3 s to answer this state
SLOW_S = 0.3


def run_once() -> tuple[np.ndarray, float]:
    keys = Keys("anymal_b")
    q_stand = get_robot("anymal_b").q_stand
    with loopback_system() as procs:
        session = client_session(procs.endpoint)
        token = session.liveliness().declare_token(keys.alive("wbc"))  # we are the controller
        pub = session.declare_publisher(keys.command)
        rows, arrivals = [], {}
        done = threading.Event()

        def on_state(sample):
            state = decode(sample.payload.to_bytes(), RobotState)
            arrivals[state.k] = time.monotonic()
            rows.append(np.concatenate([[state.k], state.base_pos_world, state.q, state.tau]))
            if state.k == SLOW_TICK:
                time.sleep(SLOW_S)
            q_ref = q_stand + 0.2 * np.sin(0.02 * state.k)
            pub.put(encode(JointCommand(k=state.k, seq=state.k, tau_ff=np.zeros(12), q_ref=q_ref,
                                        qd_ref=np.zeros(12), kp=np.full(12, 150.0),
                                        kd=np.full(12, 4.0))))
            if state.k >= TICKS:
                done.set()

        sub = session.declare_subscriber(keys.state, on_state)
        procs.start("run", "sim", "--lockstep", "--duration", str(TICKS / 400))
        assert done.wait(60), f"only {len(rows)} states arrived"
        sub.undeclare()
        token.undeclare()
        session.close()
    wait_s = arrivals[SLOW_TICK + 1] - arrivals[SLOW_TICK]
    return np.array(rows), wait_s


def test_lockstep_sim_waits_for_each_command_and_repeats_exactly():
    a, wait_a = run_once()
    b, _ = run_once()
    assert list(a[:, 0]) == list(range(TICKS + 1))
    assert wait_a >= SLOW_S * 0.9, "the sim stepped without waiting for the command"
    np.testing.assert_array_equal(a, b)
    assert np.ptp(a[:, 4]) > 0.05  # the commands really moved the joints
