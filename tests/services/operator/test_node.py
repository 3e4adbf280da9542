"""The operator over Zenoh runs on robot time: its ramps and the override's expiry follow the
``t`` of the robot clock (``sim/clock``), not the wall clock. A stand-in sim publishes the clock
of every 8th tick with a robot time that runs at a quarter of wall speed (a lockstep run on a
slow machine)."""

from __future__ import annotations

import threading
import time

from tests.helpers import blocking_publisher, client_session, loopback_system, wait_alive
from vaeloco.shared.clock import CLOCK_TICKS
from vaeloco.shared.keys import Keys
from vaeloco.shared.messages import Clock, GaitOverride, GaitParams, decode, encode

ROBOT_SPEED = 0.25  # robot seconds per wall second


def test_ramps_and_the_override_expiry_run_on_robot_time():
    keys = Keys("anymal_b")
    with loopback_system() as procs:
        session = client_session(procs.endpoint)
        # the contract's ranges (no envelope): a twist at the default 0.5 s swing is the point
        procs.start("run", "operator", "--planner-mode", "stand")
        wait_alive(session, keys.alive("operator"))
        clock_pub = blocking_publisher(session, keys.clock)
        robot_t = [0.0]
        stop = threading.Event()

        def sim() -> None:  # 400 ticks per wall second, robot time at a quarter speed
            k, start = 0, time.monotonic()
            while not stop.is_set():
                robot_t[0] = ROBOT_SPEED * (time.monotonic() - start)
                if k % CLOCK_TICKS == 0:
                    clock_pub.put(encode(Clock(k=k, t=robot_t[0])))
                k += 1
                time.sleep(0.0025)

        thread = threading.Thread(target=sim, daemon=True)
        thread.start()
        time.sleep(0.5)  # the operator has seen the first clocks

        def gait() -> GaitParams:
            reply = next(r for r in session.get(keys.gait, timeout=2.0) if r.ok is not None)
            return decode(reply.ok.payload.to_bytes(), GaitParams)

        session.put(keys.gait_set, b'{"amplitude": 1.0, "vx": 0.2}')
        t_request = robot_t[0]
        time.sleep(0.8)  # 0.2 s of robot time: vx ramps at 0.5 m/s^2 to 0.1 m/s, not 0.2
        vx_early, robot_early = gait().vx, robot_t[0] - t_request
        time.sleep(2.0)  # 0.7 s of robot time in all: at the target
        vx_late = gait().vx
        swing_nominal = gait().swing_s
        session.put(keys.override, encode(GaitOverride(seq=1, swing_s=0.25, expiry_s=1.5)))
        t_override = robot_t[0]
        time.sleep(3.0)  # 0.75 s of robot time (3 s of wall time): the override holds
        swing_held = gait().swing_s
        held_robot_s = robot_t[0] - t_override
        while robot_t[0] - t_override < 1.5 + 0.5:  # past the expiry and the ramp back
            time.sleep(0.1)
        swing_after = gait().swing_s
        stop.set()
        thread.join()
        session.close()
    assert 0.5 * robot_early * 0.8 < vx_early < 0.5 * robot_early * 1.2 + 0.02, (vx_early,
                                                                              robot_early)
    assert vx_late == 0.2
    assert held_robot_s < 1.5 and swing_held == 0.25
    assert swing_after == swing_nominal == 0.5
