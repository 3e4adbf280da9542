"""A sim reset over Zenoh resets every stateful core: the robot stands at the new pose.

Sim (lockstep), WBC and planner (stand, expert, vae) run as processes. After a reset to a pose
1.1 m away, the planner must capture the new stance (a planner that kept its old one would pull
the base back across the floor), and the WBC and the sim start from the new pose.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from tests.helpers import client_session, loopback_system, wait_alive
from vaeloco.shared.geometry import roll_pitch_yaw
from vaeloco.shared.keys import Keys
from vaeloco.shared.messages import Plan, Reset, RobotState, decode, encode

RESET = Reset(x_m=1.0, y_m=-0.5, yaw_rad=0.6)
STAND_TICKS = 400  # 1 s standing before the reset
AFTER_TICKS = 800  # 2 s after it


@pytest.mark.parametrize("planner", ["stand", "expert", "vae"])
def test_after_a_reset_the_robot_stands_at_the_new_pose(planner):
    keys = Keys("anymal_b")
    with loopback_system() as procs:
        session = client_session(procs.endpoint)
        lock = threading.Lock()
        states: list[RobotState] = []
        plans: list[Plan] = []

        def on_state(sample):
            with lock:
                states.append(decode(sample.payload.to_bytes(), RobotState))

        def on_plan(sample):
            with lock:
                plans.append(decode(sample.payload.to_bytes(), Plan))

        subs = [session.declare_subscriber(keys.state, on_state),
                session.declare_subscriber(keys.plan, on_plan)]
        procs.start("run", "wbc", "--lockstep")
        procs.start("run", "planner", "--planner-mode", planner)
        wait_alive(session, keys.alive("wbc"))
        wait_alive(session, keys.alive("planner"))
        procs.start("run", "sim", "--lockstep")

        def ticks() -> int:
            with lock:
                return states[-1].k if states else -1

        def wait_for(k: int, timeout_s: float = 120.0) -> None:
            deadline = time.monotonic() + timeout_s
            while ticks() < k and time.monotonic() < deadline:
                time.sleep(0.05)
            assert ticks() >= k, f"only {ticks()} ticks"

        wait_for(STAND_TICKS)
        session.put(keys.reset, encode(RESET))
        reset_k = ticks()
        wait_for(reset_k + AFTER_TICKS)
        for sub in subs:
            sub.undeclare()
        session.close()
    with lock:
        after = [s for s in states if s.k > reset_k + AFTER_TICKS // 2]
        last_plan = plans[-1]
    pos = np.array([s.base_pos_world for s in after])
    yaw = roll_pitch_yaw(np.array([s.base_quat_world for s in after]))[:, 2]
    # The stand planner holds the new pose; the expert trots in place there (no twist), the VAE
    # planner stands there (amplitude 0) once its encoder window has refilled.
    tolerance_m, tolerance_rad = (0.03, 0.05) if planner == "stand" else (0.15, 0.2)
    assert np.abs(pos[:, 0] - RESET.x_m).max() < tolerance_m
    assert np.abs(pos[:, 1] - RESET.y_m).max() < tolerance_m
    assert np.abs(yaw - RESET.yaw_rad).max() < tolerance_rad
    assert pos[:, 2].min() > 0.4
    if planner == "stand":
        assert min(s.contact.min() for s in after) == 1.0
    np.testing.assert_allclose(last_plan.base_pos_world[0][:2], [RESET.x_m, RESET.y_m],
                               atol=tolerance_m)
