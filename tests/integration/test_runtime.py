"""The service runtime over real processes: heartbeat, liveliness, and the sim's stale-command
fallback to holding, then damping, reported on its error key."""

import signal
import threading
import time

import numpy as np
import zenoh

from tests.helpers import blocking_publisher, client_session, loopback_system, wait_alive
from vaeloco.shared.keys import Keys
from vaeloco.shared.messages import Error, JointCommand, RobotState, Stats, decode, encode
from vaeloco.shared.robots import get_robot


def test_heartbeat_at_1hz_and_liveliness_vanishes_when_killed():
    keys = Keys("anymal_b")
    with loopback_system() as procs:
        session = client_session(procs.endpoint)
        beats, liveliness = [], []
        sub = session.declare_subscriber(
            keys.stats("operator"),
            lambda s: beats.append((time.monotonic(), decode(s.payload.to_bytes(), Stats))))
        live = session.liveliness().declare_subscriber(
            keys.alive("operator"), lambda s: liveliness.append((time.monotonic(), s.kind)))
        operator = procs.start("run", "operator")
        wait_alive(session, keys.alive("operator"))
        time.sleep(3.5)
        operator.send_signal(signal.SIGKILL)
        killed_at = time.monotonic()
        operator.wait()
        time.sleep(1.0)
        sub.undeclare()
        live.undeclare()
        session.close()
    assert 3 <= len(beats) <= 5
    periods = np.diff([t for t, _ in beats])
    assert np.all(np.abs(periods - 1.0) < 0.2), periods
    assert [b.seq for _, b in beats] == list(range(beats[0][1].seq, beats[0][1].seq + len(beats)))
    gone = [t for t, kind in liveliness if kind == zenoh.SampleKind.DELETE]
    assert gone and gone[0] - killed_at < 0.5, "the token outlived the process"


def test_sim_holds_then_falls_back_to_damping_when_commands_stop_and_says_so():
    keys = Keys("anymal_b")
    q_stand = get_robot("anymal_b").q_stand
    with loopback_system() as procs:
        session = client_session(procs.endpoint)
        pub = blocking_publisher(session, keys.command)
        errors, stats, states = [], [], []
        lock = threading.Lock()
        sending = threading.Event()
        sending.set()

        def on_state(sample):
            state = decode(sample.payload.to_bytes(), RobotState)
            with lock:
                states.append(state)
            if sending.is_set():  # a controller holding the stance
                pub.put(encode(JointCommand(k=state.k, seq=state.k, tau_ff=np.zeros(12),
                                            q_ref=q_stand, qd_ref=np.zeros(12),
                                            kp=np.full(12, 200.0), kd=np.full(12, 5.0))))

        subs = [session.declare_subscriber(keys.state, on_state),
                session.declare_subscriber(keys.error("sim"), lambda s: errors.append(
                    decode(s.payload.to_bytes(), Error))),
                session.declare_subscriber(keys.stats("sim"), lambda s: stats.append(
                    (time.monotonic(), decode(s.payload.to_bytes(), Stats))))]
        procs.start("run", "sim", "--drive-hold-s", "1.5")
        wait_alive(session, keys.alive("sim"))
        time.sleep(2.0)
        with lock:
            height_commanded = states[-1].base_pos_world[2]
        mode_while_commanded = stats[-1][1].mode
        sending.clear()  # the controller dies
        stopped_at = time.monotonic()
        time.sleep(1.0)
        with lock:
            height_holding = states[-1].base_pos_world[2]
        time.sleep(2.5)
        with lock:
            height_after = states[-1].base_pos_world[2]
        for sub in subs:
            sub.undeclare()
        session.close()
    assert mode_while_commanded == "command"
    # The stats come once a second: the ones sent well after the stop (50 ms to go stale) and
    # before the 1.5 s hold ends say so (the last one before 1.0 s may predate the switch).
    modes_holding = [st.mode for t, st in stats if stopped_at + 0.3 < t < stopped_at + 1.5]
    assert modes_holding and set(modes_holding) == {"hold"}, modes_holding
    assert height_holding > height_commanded - 0.01  # held up
    assert any("hold" in e.reason for e in errors)
    assert stats[-1][1].mode == "damping"
    assert any("damping" in e.reason for e in errors)
    assert height_after < height_commanded - 0.05  # damping alone does not hold the robot up
