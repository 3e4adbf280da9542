"""Unit tests of the expert planner's parts (no sim): swing trajectory, footholds, leg
kinematics, the ZMP-constrained base motion and the plan it produces."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vaeloco.services.planner.base_motion import BaseMotionConfig, BaseMotionPlanner, SupportPhase
from vaeloco.services.planner.expert import ExpertPlanner, ExpertPlannerConfig
from vaeloco.services.planner.footholds import (
    FootholdConfig,
    clip_shift,
    neutral_foothold_world,
    pose_after,
)
from vaeloco.services.planner.leg_ik import LegKinematics
from vaeloco.services.planner.swing import swing_foot
from vaeloco.shared.clock import TICK_S
from vaeloco.shared.geometry import rotation_matrix_from_quat_wxyz
from vaeloco.shared.messages import Plan, RobotState, decode, encode
from vaeloco.shared.robots import ROBOT_NAMES, get_robot
from vaeloco.shared.zmp import signed_distance_to_line

DT = TICK_S


# ------------------------------------------------------------------------------ swing
def test_swing_reaches_the_step_height_with_zero_end_velocities():
    start, target = np.array([0.1, 0.2, 0.031]), np.array([0.35, 0.15, 0.031])
    s = np.linspace(0.0, 1.0, 2001)
    pos, vel = swing_foot(start, target, s, 0.10, 1 / 0.5)
    assert np.allclose(pos[0], start) and np.allclose(pos[-1], target)
    apex = int(np.argmax(pos[:, 2]))
    assert s[apex] == pytest.approx(0.5, abs=1e-3)
    assert pos[apex, 2] - 0.031 == pytest.approx(0.10, abs=1e-6)
    assert np.allclose(vel[[0, -1]], 0.0, atol=1e-12)
    # Velocities are the time derivative (swing of 0.5 s: ds/dt = 2).
    numeric = np.gradient(pos, s, axis=0) * 2.0
    assert np.allclose(vel[1:-1], numeric[1:-1], atol=2e-3)
    # Horizontal motion is monotonic (no overshoot of the foothold).
    assert (np.diff(pos[:, 0]) >= -1e-12).all()


# ------------------------------------------------------------------------------ footholds
def test_neutral_foothold_is_the_hip_at_mid_stance_under_the_command():
    hip = np.array([0.34, 0.25])
    straight = neutral_foothold_world(np.array([1.0, 2.0]), 0.0, np.array([0.4, 0.0]), 0.0,
                                      hip, 0.5)
    assert np.allclose(straight, [1.0 + 0.2 + 0.34, 2.0 + 0.25])
    # Turning: compare with a fine numerical integration of the twist.
    yaw0, v, wz, t = 0.3, np.array([0.3, -0.1]), 0.5, 0.8
    pos, yaw = np.zeros(2), yaw0
    for _ in range(8000):
        c, s = math.cos(yaw), math.sin(yaw)
        pos = pos + np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]]) * (t / 8000)
        yaw += wz * t / 8000
    arc, arc_yaw = pose_after(np.zeros(2), yaw0, v, wz, t)
    assert np.allclose(arc, pos, atol=1e-4) and arc_yaw == pytest.approx(yaw)
    foothold = neutral_foothold_world(np.zeros(2), yaw0, v, wz, hip, t)
    c, s = math.cos(arc_yaw), math.sin(arc_yaw)
    assert np.allclose(foothold, arc + np.array([c * hip[0] - s * hip[1],
                                                 s * hip[0] + c * hip[1]]))


def test_foothold_shift_is_clipped_in_the_heading_frame():
    config = FootholdConfig(max_shift_m=(0.2, 0.1))
    yaw = math.pi / 2  # heading along world y
    clipped = clip_shift(np.array([0.5, 0.5]), yaw, config)
    # World x is the heading's -y axis (limit 0.1), world y its x axis (limit 0.2).
    assert np.allclose(clipped, [0.1, 0.2])
    assert np.allclose(clip_shift(np.array([0.05, -0.03]), yaw, config), [0.05, -0.03])


# ------------------------------------------------------------------------------ leg kinematics
@pytest.mark.parametrize("robot_name", ROBOT_NAMES)
def test_leg_kinematics_matches_pinocchio_and_inverts(robot_name):
    robot = get_robot(robot_name)
    legs = LegKinematics(robot)
    rng = np.random.default_rng(1)
    q = robot.q_stand + rng.uniform(-0.3, 0.3, (6, 12))
    feet, jac = legs.forward(q)
    for i in range(len(q)):
        q_pin = robot.pin_configuration(np.zeros(3), np.array([1.0, 0, 0, 0]), q[i])
        assert np.allclose(feet[i], robot.foot_positions_world(q_pin), atol=1e-12)
    eps = 1e-7
    for j in range(3):
        dq = q.copy()
        dq[:, j::3] += eps
        numeric = (legs.forward(dq)[0] - feet) / eps
        assert np.allclose(numeric, jac[..., j], atol=1e-5)
    solved, _, error = legs.inverse(feet, np.tile(robot.q_stand, (len(q), 1)))
    assert error < 5e-5  # the tolerance, or the error before a last step below 1e-4 rad (0.5 m leg)
    assert np.allclose(legs.forward(solved)[0], feet, atol=1e-5)  # the IK tolerance, m
    vel = rng.normal(0.0, 0.5, (len(q), 4, 3))
    rates = legs.joint_rates(jac, vel)
    assert np.allclose(np.einsum("nlij,nlj->nli", jac, rates.reshape(-1, 4, 3)), vel, atol=1e-4)


# ------------------------------------------------------------------------------ base motion
def trot_phases(shift_b: bool) -> list[SupportPhase]:
    """Rest of a swing of pair A (support B), full stance, swing B (support A), ..."""
    lf, rf, lh, rh = (np.array(p) for p in ([0.34, 0.25], [0.34, -0.25], [-0.34, 0.25],
                                            [-0.34, -0.25]))
    line_b, line_a = np.array([rf, lh]), np.array([lf, rh])
    polygon = np.array([lf, rf, lh, rh])
    return [SupportPhase(0.3, line_b), SupportPhase(0.075, polygon),
            SupportPhase(0.5, line_a), SupportPhase(0.075, polygon),
            SupportPhase(0.5, line_b, 0 if shift_b else None)]


def integrate_lipm(motion, com, vel, times: np.ndarray) -> np.ndarray:
    """c'' = w^2 (c - p(t)) with the motion's ZMP, semi-implicit Euler at 0.1 ms."""
    out, t, dt = [], 0.0, 1e-4
    for target in times:
        while t < target - 1e-12:
            acc = motion.omega_hz**2 * (com - motion.zmp_at(np.array([t]))[0])
            vel = vel + acc * dt
            com = com + vel * dt
            t += dt
        out.append(com.copy())
    return np.array(out)


def test_base_motion_is_a_pendulum_motion_with_the_zmp_on_the_support_lines():
    planner = BaseMotionPlanner(BaseMotionConfig())
    com0, vel0 = np.array([0.02, -0.01]), np.array([0.25, 0.05])
    v_ref = np.tile([0.3, 0.0], (5, 1))
    motion = planner.plan(com0, vel0, trot_phases(True), v_ref, 0.46, 0.0, (0.2, 0.15))
    times = np.linspace(0.0, 1.4, 57)
    pos, vel, acc = motion.com_at(times)
    assert np.allclose(pos[0], com0) and np.allclose(vel[0], vel0)
    # (The pendulum is unstable: integration errors grow as e^(w t), so compare the first 0.5 s.)
    early = times <= 0.5
    assert np.allclose(integrate_lipm(motion, com0, vel0, times[early]), pos[early], atol=5e-4)
    assert np.allclose(acc, motion.omega_hz**2 * (pos - motion.zmp_at(times)), atol=1e-9)
    # In two-foot stance the planned ZMP is on the line of the stance pair (shifted for B).
    t_line = np.linspace(0.001, 0.299, 30)
    zmp = motion.zmp_at(t_line)
    d = signed_distance_to_line(zmp, np.tile([0.34, -0.25], (30, 1)),
                                np.tile([-0.34, 0.25], (30, 1)), np.tile([1.0, 0.0], (30, 1)))
    assert np.abs(d).max() < 1e-9
    shift = motion.shifts_xy[0]
    t_line = np.linspace(0.951, 1.449, 30)
    d = signed_distance_to_line(motion.zmp_at(t_line), np.tile(np.add([0.34, -0.25], shift),
                                                                 (30, 1)),
                                np.tile(np.add([-0.34, 0.25], shift), (30, 1)),
                                np.tile([1.0, 0.0], (30, 1)))
    assert np.abs(d).max() < 1e-9
    # Tracking: the CoM moves forward at about the reference speed over the horizon.
    assert (pos[-1, 0] - pos[0, 0]) / 1.4 == pytest.approx(0.3, abs=0.08)


def test_base_motion_keeps_the_zmp_inside_the_supports_after_a_kick():
    config = BaseMotionConfig()
    planner = BaseMotionPlanner(config)
    v_ref = np.zeros((5, 2))
    # A CoM running sideways at 0.8 m/s: the unbounded solution would leave the supports.
    motion = planner.plan(np.zeros(2), np.array([0.0, 0.8]), trot_phases(True), v_ref, 0.46,
                          0.0, (0.2, 0.15))
    assert planner.constrained_solves == 1
    assert np.abs(motion.shifts_xy) .max() <= 0.2 + 1e-6
    assert abs(motion.shifts_xy[0, 1]) <= 0.15 + 1e-6
    # Full stance (0.3 .. 0.375 s; its last knot is already on the next line): inside the feet's
    # rectangle less the margin.
    zmp = motion.zmp_at(np.linspace(0.301, 0.337, 20))
    margin = config.zmp_margin_m - 1e-6
    assert (np.abs(zmp[:, 0]) <= 0.34 - margin).all()
    assert (np.abs(zmp[:, 1]) <= 0.25 - margin).all()
    # Along the current line: between the feet.
    zmp = motion.zmp_at(np.linspace(0.0, 0.299, 20))
    assert (np.abs(zmp[:, 0]) <= 0.34).all()


# ------------------------------------------------------------------------------ the plan
def stand_state(robot_name: str, k: int = 0) -> RobotState:
    robot = get_robot(robot_name)
    s = robot.stand_state()
    feet = robot.foot_positions_world(robot.pin_configuration(s.base_pos_world,
                                                              s.base_quat_wxyz, s.q))
    feet_base = (feet - s.base_pos_world) @ rotation_matrix_from_quat_wxyz(s.base_quat_wxyz)
    return RobotState(k=k, t=k * DT, seq=k, base_pos_world=s.base_pos_world,
                      base_quat_world=s.base_quat_wxyz, base_twist_base=np.zeros(6), q=s.q,
                      qd=np.zeros(12), tau=np.zeros(12), foot_pos_base=feet_base.reshape(12),
                      foot_force_world=np.zeros(12), contact=np.ones(4))


def at_tick(state: RobotState, k: int) -> RobotState:
    return RobotState(**{**{f: getattr(state, f) for f in state.field_specs()},
                         "k": k, "t": k * DT, "seq": k})


@pytest.mark.parametrize("robot_name", ROBOT_NAMES)
def test_plan_contract_and_kinematic_consistency(robot_name):
    robot = get_robot(robot_name)
    config = ExpertPlannerConfig()
    planner = ExpertPlanner(config, robot)
    state = stand_state(robot_name)
    gait = config.gait(0.3, 0.1, 0.2)
    plans: list[Plan] = [planner.plan(at_tick(state, k), gait) for k in range(200)]
    plan = plans[-1]
    assert plan.source == "expert" and plan.swing_reference == "feet" and plan.k == 199
    assert plan.base_pos_world.shape == (config.horizon, 3) and plan.q.shape == (20, 12)
    assert plan.gait is gait
    assert np.array_equal(planner.contact_now, plan.contact[0])
    decode(encode(plan), Plan)  # satisfies the message contract
    assert np.allclose(np.linalg.norm(plan.base_quat_world, axis=1), 1.0)
    # Row 0 starts from the measured base (within the base re-solve tolerance: between solves
    # the last solution is evaluated), level, at the planned height.
    assert np.allclose(plan.base_pos_world[0, 0:2], state.base_pos_world[0:2],
                       atol=config.base_replan_com_error_m)
    assert np.allclose(plan.base_pos_world[:, 2], planner.base_height_m)
    # The joint rows put the feet where the plan says (IK), for every row.
    for i in (0, 10, 19):
        q_pin = robot.pin_configuration(plan.base_pos_world[i], plan.base_quat_world[i],
                                        plan.q[i])
        feet = robot.foot_positions_world(q_pin)
        assert np.allclose(feet, plan.foot_pos_world[i].reshape(4, 3), atol=1e-4)
    # Velocities are consistent with the rows (finite differences over the horizon).
    numeric = np.diff(plan.foot_pos_world, axis=0) * 400
    mean_vel = 0.5 * (plan.foot_vel_world[1:] + plan.foot_vel_world[:-1])
    assert np.allclose(numeric, mean_vel, atol=2e-3)
    numeric_q = np.diff(plan.q, axis=0) * 400
    assert np.allclose(numeric_q, 0.5 * (plan.qd[1:] + plan.qd[:-1]), atol=0.05)
    # The first full stance lasts start_stance_s, then the diagonal pair LF + RH lifts.
    contacts = np.array([p.contact[0] for p in plans])
    first_swing = int(np.argmax(contacts[:, 0] == 0))
    assert first_swing * DT == pytest.approx(config.start_stance_s, abs=DT)
    assert np.array_equal(contacts[first_swing], [0, 1, 1, 0])


@pytest.mark.parametrize("robot_name", ROBOT_NAMES)
def test_base_motion_is_solved_on_new_segments_and_disturbances_and_evaluated_between(
        robot_name):
    config = ExpertPlannerConfig()
    planner = ExpertPlanner(config, get_robot(robot_name))
    state = stand_state(robot_name)
    gait = config.gait()
    segments, solved = [], []
    for k in range(400):
        before = planner.base_solves
        plan = planner.plan(at_tick(state, k), gait)
        segments.append(planner.last_phase.segment)
        solved.append(planner.base_solves > before)
        if solved[-1]:  # a fresh solution starts at the measured base exactly
            assert np.allclose(plan.base_pos_world[0, 0:2], state.base_pos_world[0:2],
                               atol=1e-9)
    solved = np.array(solved)
    new_segment = np.concatenate([[True], np.diff(segments) != 0])
    assert solved[new_segment].all()
    gaps = np.diff(np.flatnonzero(solved))
    assert gaps.max() <= config.base_replan_ticks
    assert solved.mean() < 0.35  # mostly evaluated
    # A kick (the measured CoM leaves the solved motion) is answered on the next tick, though
    # neither the segment nor the solution's age asks for a solve.
    k = 400
    while True:
        before = planner.base_solves
        planner.plan(at_tick(state, k), gait)
        k += 1
        if planner.base_solves > before:
            break
    segment = planner.last_phase.segment
    kicked = RobotState(**{**{f: getattr(state, f) for f in state.field_specs()}, "k": k,
                           "t": k * DT, "seq": k,
                           "base_twist_base": np.array([0.0, 0.3, 0.0, 0.0, 0.0, 0.0])})
    before = planner.base_solves
    planner.plan(kicked, gait)
    assert planner.last_phase.segment == segment
    assert planner.base_solves == before + 1


# ------------------------------------------------------------------------------ measurements
def test_gait_measurements_from_contact_flags_and_foot_heights():
    from vaeloco import gait_metrics as em

    # LF + RH swing 200 ticks, full stance 30, RF + LH swing 200, full stance 30, ... (400 Hz)
    pattern = ([[0, 1, 1, 0]] * 200 + [[1, 1, 1, 1]] * 30 + [[1, 0, 0, 1]] * 200
               + [[1, 1, 1, 1]] * 30)
    contact = np.array([[1, 1, 1, 1]] * 50 + pattern * 3, dtype=float)
    contact[60, 0] = 1.0  # a one-tick flicker inside a swing is not a swing of its own
    swings = em.swing_durations_s(contact, DT)
    assert np.median(swings) == pytest.approx(0.5)
    # The flicker splits LF's first swing; its 25 ms head is no swing, 189 ticks are left.
    assert len(swings) == 4 * 3 and swings.min() == pytest.approx(189 * DT)
    stances = em.full_stance_durations_s(contact, DT)
    assert stances.tolist() == pytest.approx([30 * DT] * 5)
    z = np.where(contact > 0.5, 0.031, 0.131)
    assert em.apex_clearances_m(z, contact, 0.031, DT) == pytest.approx(0.1)
    t = np.arange(1600) * DT
    command = np.zeros((1600, 3))
    command[800:] = [0.3, 0.0, 0.2]
    twist = np.zeros((1600, 6))
    twist[800:, 0], twist[800:, 5] = 0.25, 0.2
    lin, ang = em.twist_tracking_errors(t, twist, command, settle_s=1.0)
    assert lin == pytest.approx([0.0, 0.05]) and ang == pytest.approx([0.0, 0.0])
