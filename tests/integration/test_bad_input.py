"""Every subscribed key of the running services gets garbage: each is rejected, explained on the
service's error key and counted, the service keeps running, and its state does not change."""

import threading
import time

import numpy as np

from tests.helpers import bad_payloads, client_session, loopback_system, valid_message, wait_alive
from vaeloco.shared.keys import Keys
from vaeloco.shared.messages import (
    Error,
    GaitParams,
    JointCommand,
    Push,
    Reset,
    RobotState,
    Stats,
    decode,
    encode,
)

GAIT_JSON_BAD = [b'{"swing_s": NaN}', b'{"swing_s": 0.01}', b'{"bogus": 1}', b'{"swing_s": "x"}',
                 b"not json", b'{"swing_s": 0.2', b"{}", b'{"vx": 1e400}']


def future_command() -> bytes:
    cmd = valid_message(JointCommand, np.random.default_rng(0))
    cmd = JointCommand(k=10**9, seq=0, tau_ff=np.full(12, 40.0), q_ref=cmd.q_ref,
                       qd_ref=cmd.qd_ref, kp=cmd.kp, kd=cmd.kd)
    return encode(cmd)


def test_services_reject_bad_input_and_carry_on():
    keys = Keys("anymal_b")
    sent = {
        keys.command: bad_payloads(JointCommand) + [future_command()],
        keys.push: bad_payloads(Push, seed=1),
        keys.reset: bad_payloads(Reset, seed=2),
        keys.gait_set: bad_payloads(GaitParams, seed=3, partial=True) + GAIT_JSON_BAD,
    }
    with loopback_system() as procs:
        session = client_session(procs.endpoint)
        errors: dict[str, list[Error]] = {"sim": [], "operator": []}
        stats: dict[str, Stats] = {}
        states: list[RobotState] = []
        lock = threading.Lock()

        def on_error(sample):
            err = decode(sample.payload.to_bytes(), Error)
            with lock:
                errors[err.service].append(err)

        def on_stats(sample):
            s = decode(sample.payload.to_bytes(), Stats)
            with lock:
                stats[s.service] = s

        def on_state(sample):
            with lock:
                states.append(decode(sample.payload.to_bytes(), RobotState))

        subs = [session.declare_subscriber(keys.error(s), on_error) for s in errors]
        subs += [session.declare_subscriber(keys.stats(s), on_stats) for s in errors]
        subs.append(session.declare_subscriber(keys.state, on_state))
        procs.start("run", "operator")
        procs.start("run", "sim")
        wait_alive(session, keys.alive("operator"))
        wait_alive(session, keys.alive("sim"))
        time.sleep(1.5)  # let the robot settle in freeze
        gait_before = decode(next(iter(session.get(keys.gait))).ok.payload.to_bytes(), GaitParams)
        with lock:
            height_before = states[-1].base_pos_world[2]
        for key, payloads in sent.items():
            for payload in payloads:
                session.put(key, payload)
                time.sleep(0.005)
        expected = {"sim": sum(len(sent[k]) for k in (keys.command, keys.push, keys.reset)),
                    "operator": len(sent[keys.gait_set])}
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            with lock:
                done = all(len(errors[s]) >= n and stats.get(s) is not None
                           and stats[s].msgs_rejected >= n for s, n in expected.items())
            if done:
                break
            time.sleep(0.1)
        time.sleep(1.2)  # one more heartbeat: counts must not overshoot either
        gait_after = decode(next(iter(session.get(keys.gait))).ok.payload.to_bytes(), GaitParams)
        with lock:
            recent = states[-400:]
            final_stats = dict(stats)
            final_errors = {s: list(e) for s, e in errors.items()}
        for sub in subs:
            sub.undeclare()
        session.close()
        alive = [p.poll() is None for p in procs.procs]
    assert all(alive), "a service died from bad input"
    for service, n in expected.items():
        assert len(final_errors[service]) == n, (service, [e.reason for e in final_errors[service]])
        assert final_stats[service].msgs_rejected == n
        assert all(e.reason for e in final_errors[service])
    assert final_stats["sim"].mode == "freeze"  # no bad command ever took hold of the drives
    assert all(abs(s.base_pos_world[2] - height_before) < 0.005 for s in recent)
    assert recent[-1].k - recent[0].k == len(recent) - 1  # still stepping, nothing skipped
    assert vars(gait_after) == vars(gait_before)
