"""Lockstep over Zenoh: the sim waits for command k (and for every service that steers it)
before stepping, so runs repeat exactly."""

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from tests.helpers import blocking_publisher, client_session, loopback_system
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
        pub = blocking_publisher(session, keys.command)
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


DEMO_S = 9.0  # the push scenario: trot from 1 s, 250 ms swing at 3 s, the push at 6 s
BUSY_LOOPS = 1  # beside the suite's other worker: both cores busy


def record_demo(credentials: Path, busy_loops: int = 0) -> dict[str, list[bytes]]:
    """``vaeloco up --lockstep`` of the push scenario with a responding monitor (every service a
    process, logged in through the router); the raw payloads a user's session received."""
    from vaeloco.launcher import free_port, wait_for_port

    keys = Keys("anymal_b")
    port = free_port()
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"])
            for _ in range(busy_loops)]
    up = subprocess.Popen([sys.executable, "-m", "vaeloco.cli", "--log-level", "WARNING", "up",
                           "--lockstep", "--scenario", "push", "--monitor-respond",
                           "--duration", f"{DEMO_S:g}", "--port", str(port),
                           "--credentials", str(credentials)], start_new_session=True)
    received: dict[str, list[bytes]] = {keys.state: [], keys.override: [], keys.gait: [],
                                        keys.push: []}
    lock = threading.Lock()

    def on_sample(sample) -> None:
        with lock:
            received[str(sample.key_expr)].append(sample.payload.to_bytes())

    try:
        wait_for_port(port, 60.0)
        session = client_session(f"tcp/127.0.0.1:{port}", credentials)
        subs = [session.declare_subscriber(key, on_sample) for key in received]
        assert up.wait(timeout=600) == 0
        for sub in subs:
            sub.undeclare()
        session.close()
    finally:
        for process in busy:
            process.kill()
        if up.poll() is None:
            os.killpg(up.pid, signal.SIGKILL)
            up.wait()
    return received


PUSH_TICK = 6 * 400


def test_two_lockstep_demos_are_bit_identical_even_on_a_loaded_machine(tmp_path):
    credentials = tmp_path / "credentials"
    quiet = record_demo(credentials)
    loaded = record_demo(credentials, busy_loops=BUSY_LOOPS)
    keys = Keys("anymal_b")
    states = [decode(p, RobotState) for p in quiet[keys.state]]
    assert [s.k for s in states] == list(range(round(DEMO_S * 400) + 1))
    # what steered the run happened: the scenario's gait changes and its push
    assert len(quiet[keys.gait]) > 10 and len(quiet[keys.push]) == 1
    assert quiet[keys.override], "the responding monitor did not answer the push"
    lateral_mps = np.array([s.base_twist_base[1] for s in states])
    assert (np.abs(lateral_mps[PUSH_TICK:PUSH_TICK + 400]).max()
            > 2 * np.abs(lateral_mps[:PUSH_TICK]).max())
    # every byte the same in the second run, made beside a busy loop: what steered it (the
    # gait stream, the push) and every state, through the gait changes and the push
    for key in (keys.gait, keys.push, keys.override):
        assert quiet[key] == loaded[key], f"{key} differs between the runs"
    a, b = quiet[keys.state], loaded[keys.state]
    first = next((i for i, (x, y) in enumerate(zip(a, b, strict=True)) if x != y), None)
    assert first is None, f"the two runs part at tick {first}"
