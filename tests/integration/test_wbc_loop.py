"""Sim, stand planner and whole-body controller as separate processes on loopback, in lockstep:
standing, swaying and standing on three legs, measured from the sim's own RobotState stream."""

import signal
import subprocess
import threading
import time
from dataclasses import dataclass, field

import numpy as np
import pytest
import zenoh

from tests.helpers import Processes, blocking_publisher, client_session, loopback_system, wait_alive
from vaeloco.services.planner.stand import STAND_SAG_M
from vaeloco.shared.geometry import rotation_matrix_from_quat_wxyz
from vaeloco.shared.keys import Keys
from vaeloco.shared.messages import Error, Plan, RobotState, Stats, decode
from vaeloco.shared.robots import ROBOT_NAMES, get_robot

DEG = np.pi / 180


@dataclass
class Stream:
    states: dict[int, RobotState] = field(default_factory=dict)
    plans: dict[int, Plan] = field(default_factory=dict)
    errors: list[Error] = field(default_factory=list)
    stats: list[Stats] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def subscribe(self, session, keys: Keys) -> list:
        def put(store, cls):
            def on_sample(sample):
                msg = decode(sample.payload.to_bytes(), cls)
                with self.lock:
                    if isinstance(store, dict):
                        store[msg.k] = msg
                    else:
                        store.append(msg)
            return on_sample

        return [session.declare_subscriber(keys.state, put(self.states, RobotState)),
                session.declare_subscriber(keys.plan, put(self.plans, Plan)),
                session.declare_subscriber(keys.error("sim"), put(self.errors, Error)),
                session.declare_subscriber(keys.error("wbc"), put(self.errors, Error)),
                session.declare_subscriber(keys.stats("sim"), put(self.stats, Stats))]

    def arrays(self, t_from_s: float) -> tuple[list[RobotState], list[np.ndarray]]:
        """States from ``t_from_s`` on, with the plan row planned for the same tick."""
        with self.lock:
            ks = sorted(k for k, s in self.states.items() if s.t >= t_from_s)
            states = [self.states[k] for k in ks]
            plans = dict(self.plans)
        refs = []
        for state in states:  # the plan made for this tick (lockstep), else the one before it
            plan = plans.get(state.k) or plans.get(state.k - 1)
            if plan is None:
                refs.append(None)
                continue
            row = state.k - plan.k
            refs.append(np.concatenate([plan.base_pos_world[row], plan.base_quat_world[row]]))
        return states, refs


@dataclass
class Loop:
    session: zenoh.Session
    subscribers: list
    stream: Stream
    wbc: subprocess.Popen
    planner: subprocess.Popen
    sim: subprocess.Popen

    def close(self) -> None:
        for sub in self.subscribers:
            sub.undeclare()
        self.session.close()


def start_loop(procs: Processes, robot: str, *planner_args: str,
               duration_s: float | None) -> Loop:
    session = client_session(procs.endpoint)
    keys = Keys(robot)
    stream = Stream()
    subs = stream.subscribe(session, keys)
    wbc = procs.start("run", "wbc", "--robot", robot, "--lockstep")
    planner = procs.start("run", "planner", "--robot", robot, *planner_args)
    wait_alive(session, keys.alive("wbc"))
    wait_alive(session, keys.alive("planner"))
    sim_args = ["--duration", f"{duration_s:g}"] if duration_s is not None else []
    sim = procs.start("run", "sim", "--robot", robot, "--lockstep", *sim_args)
    return Loop(session, subs, stream, wbc, planner, sim)


def run_loop(robot: str, *planner_args: str, duration_s: float) -> Stream:
    with loopback_system() as procs:
        loop = start_loop(procs, robot, *planner_args, duration_s=duration_s)
        assert loop.sim.wait(timeout=30 + 10 * duration_s) == 0
        time.sleep(0.2)
        loop.close()
    return loop.stream


def tilt_and_yaw(quat_wxyz: np.ndarray) -> tuple[float, float]:
    w, x, y, z = quat_wxyz
    up_z = 1 - 2 * (x * x + y * y)  # z component of the base's z axis in world
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return float(np.arccos(np.clip(up_z, -1, 1))), float(yaw)


def quat_angle(a: np.ndarray, b: np.ndarray) -> float:
    return float(2 * np.arccos(np.clip(abs(np.dot(a, b)), -1.0, 1.0)))


# The same behaviours for 10 s, in one process: tests/services/wbc/test_closed_loop.py. Here the
# three services are processes over Zenoh, for as long as it takes to show the same.
@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_stands_5_s_on_height_and_level(robot):
    stream = run_loop(robot, duration_s=6.0)
    states, _ = stream.arrays(t_from_s=1.0)
    assert states[-1].t > 5.9 and len(states) >= 0.99 * 5 * 400
    target_m = get_robot(robot).base_height_stand_m - STAND_SAG_M
    height_err = np.array([abs(s.base_pos_world[2] - target_m) for s in states])
    tilt = np.array([tilt_and_yaw(s.base_quat_world)[0] for s in states])
    assert height_err.max() < 0.01, f"height error up to {height_err.max():.4f} m"
    assert tilt.max() < 1 * DEG, f"orientation error up to {tilt.max() / DEG:.2f}°"
    assert all(s.contact.all() for s in states)


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_sways_5_cm_and_10_degrees_at_half_a_hertz(robot):
    stream = run_loop(robot, "--sway-lateral", "0.05", "--sway-yaw", f"{10 * DEG}",
                      "--sway-hz", "0.5", duration_s=6.0)
    states, refs = stream.arrays(t_from_s=2.0)
    pos_err = np.array([s.base_pos_world[:2] - r[:2] for s, r in zip(states, refs, strict=True)])
    rot_err = np.array([quat_angle(s.base_quat_world, r[3:]) for s, r in
                        zip(states, refs, strict=True)])
    lateral = np.array([s.base_pos_world[1] for s in states])
    yaw = np.array([tilt_and_yaw(s.base_quat_world)[1] for s in states])
    assert np.ptp(lateral) > 0.09 and np.ptp(yaw) > 18 * DEG  # it really swayed
    assert np.sqrt(np.mean(np.sum(pos_err**2, axis=1))) < 0.01
    assert np.sqrt(np.mean(rot_err**2)) < 1 * DEG


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_stands_on_three_legs_with_a_foot_lifted_10_cm_for_5_s(robot):
    stream = run_loop(robot, "--lift-leg", "LF", duration_s=9.0)
    radius = get_robot(robot).foot_radius_m
    states, _ = stream.arrays(t_from_s=3.8)
    assert states[-1].t > 8.9
    lifted = []
    for s in states:
        rot = rotation_matrix_from_quat_wxyz(s.base_quat_world)
        foot_world = s.base_pos_world + rot @ s.foot_pos_base.reshape(4, 3)[0]
        lifted.append(foot_world[2] - radius)
    assert min(lifted) > 0.08 and max(lifted) < 0.12, (min(lifted), max(lifted))
    assert all(s.contact[1:].all() and not s.contact[0] for s in states)
    assert min(s.base_pos_world[2] for s in states) > 0.35


def test_killing_the_planner_leaves_the_robot_standing():
    robot = "anymal_b"
    with loopback_system() as procs:
        loop = start_loop(procs, robot, duration_s=8.0)
        stream = loop.stream
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            with stream.lock:
                if stream.states and max(stream.states) > 2.0 * 400:
                    break
            time.sleep(0.05)
        loop.planner.send_signal(signal.SIGKILL)
        assert loop.sim.wait(timeout=120) == 0
        loop.close()
    states, _ = stream.arrays(t_from_s=3.0)
    assert states[-1].t > 7.9
    heights = np.array([s.base_pos_world[2] for s in states])
    assert np.ptp(heights) < 0.01 and heights.min() > 0.4
    assert any("holding the stance" in e.reason for e in stream.errors)


def test_killing_the_wbc_makes_the_sim_hold_the_robot_up_and_it_says_so():
    robot = "anymal_b"
    with loopback_system() as procs:
        loop = start_loop(procs, robot, duration_s=None)
        stream = loop.stream
        time.sleep(3.0)
        with stream.lock:
            modes_before = {s.mode for s in stream.stats}
            killed_at_k = max(stream.states)
        loop.wbc.send_signal(signal.SIGKILL)
        time.sleep(2.5)
        loop.close()
    assert "command" in modes_before
    assert stream.stats[-1].mode == "hold"
    assert any("hold" in e.reason and e.service == "sim" for e in stream.errors)
    heights = np.array([s.base_pos_world[2] for k, s in stream.states.items() if k > killed_at_k])
    assert heights.size > 400 and heights.min() > 0.4  # the drives hold it standing


def test_stale_state_makes_the_wbc_command_damping_and_say_so():
    from vaeloco.services.sim.core import SimCore
    from vaeloco.shared.messages import JointCommand, encode

    keys = Keys("anymal_b")
    with loopback_system() as procs:
        session = client_session(procs.endpoint)
        commands, errors = [], []
        subs = [session.declare_subscriber(keys.command, lambda s: commands.append(
                    decode(s.payload.to_bytes(), JointCommand))),
                session.declare_subscriber(keys.error("wbc"), lambda s: errors.append(
                    decode(s.payload.to_bytes(), Error)))]
        procs.start("run", "wbc")
        wait_alive(session, keys.alive("wbc"))
        pub = blocking_publisher(session, keys.state)
        core = SimCore()
        for _ in range(200):  # we are the robot for 0.5 s, then we go silent
            state, _ = core.step()
            pub.put(encode(state))
            time.sleep(0.0025)
        time.sleep(0.5)
        for sub in subs:
            sub.undeclare()
        session.close()
    assert len(commands) > 100
    assert commands[-2].kp.any()  # it was controlling
    last = commands[-1]
    assert not last.kp.any() and last.kd.all() and not last.tau_ff.any()
    assert any("no state" in e.reason and "damping" in e.reason for e in errors)
