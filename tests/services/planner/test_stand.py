"""Unit tests of the stand planner (no sim: states are built from the robot's nominal stance)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from vaeloco.services.planner.stand import STAND_SAG_M, StandPlanner, StandPlannerConfig, smoothstep
from vaeloco.shared.clock import TICK_S
from vaeloco.shared.geometry import rotation_matrix_from_quat_wxyz
from vaeloco.shared.messages import GaitParams, Plan, RobotState, decode, encode
from vaeloco.shared.robots import LEGS, ROBOT_NAMES, get_robot

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
DT = TICK_S


def stand_state(robot_name: str, k: int = 0, yaw_rad: float = 0.0) -> RobotState:
    robot = get_robot(robot_name)
    s = robot.stand_state()
    quat = np.array([math.cos(yaw_rad / 2), 0.0, 0.0, math.sin(yaw_rad / 2)])
    pos = s.base_pos_world + np.array([0.3, -0.2, 0.0])
    feet = robot.foot_positions_world(robot.pin_configuration(pos, quat, s.q))
    feet_base = (feet - pos) @ rotation_matrix_from_quat_wxyz(quat)
    return RobotState(k=k, t=k * DT, seq=k, base_pos_world=pos, base_quat_world=quat,
                      base_twist_base=np.zeros(6), q=s.q, qd=np.zeros(12), tau=np.zeros(12),
                      foot_pos_base=feet_base.reshape(12), foot_force_world=np.zeros(12),
                      contact=np.ones(4))


def plans(planner: StandPlanner, state: RobotState, seconds: float) -> list[Plan]:
    """Plans for consecutive ticks starting at ``state`` (the state itself is not advanced)."""
    out = []
    for i in range(round(seconds / DT)):
        s = RobotState(**{**{f: getattr(state, f) for f in state.field_specs()},
                          "k": state.k + i, "t": state.t + i * DT, "seq": state.seq + i})
        out.append(planner.plan(s))
    return out


def feet_fk(robot_name: str, plan: Plan, row: int) -> tuple[np.ndarray, np.ndarray]:
    """Foot positions and velocities (world) from the plan's base pose/twist and joints."""
    robot = get_robot(robot_name)
    model = robot.pin_model
    data = model.createData()
    q_pin = robot.pin_configuration(plan.base_pos_world[row], plan.base_quat_world[row],
                                    plan.q[row])
    v_pin = robot.pin_velocity(plan.base_twist_base[row], plan.qd[row])
    pin.forwardKinematics(model, data, q_pin, v_pin)
    pin.updateFramePlacements(model, data)
    pos = np.array([data.oMf[f].translation for f in robot.foot_frame_ids])
    vel = np.array([pin.getFrameVelocity(model, data, f, LWA).linear for f in robot.foot_frame_ids])
    return pos, vel


def test_smoothstep_ends_and_rate():
    assert smoothstep(-1.0) == (0.0, 0.0) and smoothstep(2.0) == (1.0, 0.0)
    value, rate = smoothstep(0.5)
    assert value == pytest.approx(0.5) and rate == pytest.approx(1.875)
    h = 1e-6
    assert (smoothstep(0.3 + h)[0] - smoothstep(0.3 - h)[0]) / (2 * h) == pytest.approx(
        smoothstep(0.3)[1], rel=1e-6)


def test_config_is_validated():
    with pytest.raises(ValueError, match="lift_leg"):
        StandPlannerConfig(lift_leg="XX")
    with pytest.raises(ValueError, match="horizon"):
        StandPlannerConfig(horizon=0)
    with pytest.raises(ValueError, match="shift_duration_s"):
        StandPlannerConfig(shift_duration_s=0.0)


@pytest.mark.parametrize("robot_name", ROBOT_NAMES)
def test_plan_contract_and_standing_defaults(robot_name):
    robot = get_robot(robot_name)
    planner = StandPlanner(StandPlannerConfig(), robot)
    state = stand_state(robot_name, k=37, yaw_rad=0.4)
    plan = planner.plan(state)
    assert plan.k == 37 and plan.source == "stand" and plan.swing_reference == "feet"
    assert plan.base_pos_world.shape == (20, 3) and plan.contact.shape == (20, 4)
    assert plan.gait.amplitude == GaitParams().amplitude == 0.0
    assert decode(encode(plan), Plan).k == 37  # satisfies the wire contract
    np.testing.assert_array_equal(plan.contact, 1.0)
    # Feet stay where they were captured.
    rot = rotation_matrix_from_quat_wxyz(state.base_quat_world)
    feet0 = state.base_pos_world + state.foot_pos_base.reshape(4, 3) @ rot.T
    np.testing.assert_allclose(plan.foot_pos_world.reshape(20, 4, 3), np.tile(feet0, (20, 1, 1)))
    # After settling: the default height, level, captured heading and xy, at rest.
    late = plans(planner, state, 0.6)[-1]
    np.testing.assert_allclose(late.base_pos_world[-1],
                               [0.3, -0.2, robot.base_height_stand_m - STAND_SAG_M], atol=1e-12)
    np.testing.assert_allclose(late.base_quat_world[-1],
                               [math.cos(0.2), 0.0, 0.0, math.sin(0.2)], atol=1e-12)
    np.testing.assert_allclose(late.base_twist_base[-1], 0.0, atol=1e-12)
    assert late.seq > plan.seq


@pytest.mark.parametrize("robot_name", ROBOT_NAMES)
def test_joints_reproduce_the_feet(robot_name):
    """q and qd are consistent with the feet: a 'joints' tracker sees the same trajectory."""
    planner = StandPlanner(StandPlannerConfig(sway_lateral_m=0.05, sway_yaw_rad=0.17,
                                              lift_leg="LH", lift_start_s=0.0,
                                              shift_duration_s=0.3, rise_duration_s=0.3),
                           get_robot(robot_name))
    state = stand_state(robot_name)
    for plan in plans(planner, state, 1.0)[::25]:
        for row in (0, 19):
            pos, vel = feet_fk(robot_name, plan, row)
            np.testing.assert_allclose(pos, plan.foot_pos_world[row].reshape(4, 3), atol=1e-7)
            np.testing.assert_allclose(vel, plan.foot_vel_world[row].reshape(4, 3), atol=1e-7)


def test_sway_amplitude_frequency_and_consistent_twist():
    cfg = StandPlannerConfig(sway_lateral_m=0.05, sway_yaw_rad=0.2, sway_frequency_hz=0.5)
    planner = StandPlanner(cfg, get_robot("anymal_b"))
    ps = plans(planner, stand_state("anymal_b"), 4.0)
    pos = np.array([p.base_pos_world[0] for p in ps])
    quat = np.array([p.base_quat_world[0] for p in ps])
    yaw = 2 * np.arctan2(quat[:, 3], quat[:, 0])
    late = np.arange(len(ps)) * DT > cfg.settle_s
    assert pos[late, 1].max() - (-0.2) == pytest.approx(0.05, abs=1e-4)
    assert pos[late, 1].min() - (-0.2) == pytest.approx(-0.05, abs=1e-4)
    assert yaw[late].max() == pytest.approx(0.2, abs=1e-4)
    # Period 2 s: the offset at t and t + 2 s agree.
    np.testing.assert_allclose(pos[400:800, 1], pos[1200:1600, 1], atol=1e-9)
    # Twist (base frame) matches the finite-differenced pose (world).
    lin_world = np.gradient(pos, DT, axis=0)
    twist = np.array([p.base_twist_base[0] for p in ps])
    rot = [rotation_matrix_from_quat_wxyz(q) for q in quat]
    lin_from_twist = np.array([r @ t[0:3] for r, t in zip(rot, twist, strict=True)])
    np.testing.assert_allclose(lin_from_twist[1:-1], lin_world[1:-1], atol=1e-4)
    np.testing.assert_allclose(twist[1:-1, 5], np.gradient(yaw, DT)[1:-1], atol=1e-3)


@pytest.mark.parametrize("leg", LEGS)
def test_lift_shifts_the_com_into_the_support_triangle_then_raises_the_foot(leg):
    robot = get_robot("anymal_b")
    cfg = StandPlannerConfig(lift_leg=leg, lift_start_s=0.5, shift_duration_s=1.0,
                             rise_duration_s=0.5, lift_hold_s=0.5)
    planner = StandPlanner(cfg, robot)
    state = stand_state("anymal_b")
    ps = plans(planner, state, 4.2)
    lifted = LEGS.index(leg)
    t = np.arange(len(ps)) * DT
    contact = np.array([p.contact[0] for p in ps])
    lift = np.array([p.foot_pos_world[0].reshape(4, 3)[lifted, 2] for p in ps]) - \
        ps[0].foot_pos_world[0].reshape(4, 3)[lifted, 2]
    t_rise = cfg.lift_start_s + cfg.shift_duration_s
    t_up = t_rise + cfg.rise_duration_s
    t_down = t_up + cfg.lift_hold_s + cfg.rise_duration_s
    # Contact schedule: lifted foot in swing from lift-off to touch-down, the others always down.
    np.testing.assert_array_equal(contact[:, lifted] == 0, (t >= t_rise) & (t < t_down))
    np.testing.assert_array_equal(np.delete(contact, lifted, axis=1), 1.0)
    assert lift[(t >= t_up) & (t < t_up + cfg.lift_hold_s)] == pytest.approx(0.10)
    assert lift[t >= t_down] == pytest.approx(0.0, abs=1e-12)
    # The rows ahead announce the lift-off: contact is a schedule, not just the present.
    k_rise = round(t_rise / DT)
    assert ps[k_rise - 10].contact[0, lifted] == 1 and ps[k_rise - 10].contact[-1, lifted] == 0
    # CoM (of the planned configuration) well inside the support triangle while the foot is up.
    model, data = robot.pin_model, robot.pin_model.createData()
    support = [i for i in range(4) if i != lifted]
    k_up = round(t_up / DT)
    p = ps[k_up]
    com = pin.centerOfMass(model, data, robot.pin_configuration(p.base_pos_world[0],
                                                                p.base_quat_world[0], p.q[0]))
    feet = p.foot_pos_world[0].reshape(4, 3)[support, 0:2]
    margins = []
    for i in range(3):
        a, b = feet[i], feet[(i + 1) % 3]
        c = feet[(i + 2) % 3]
        edge = b - a
        normal = np.array([-edge[1], edge[0]]) / np.linalg.norm(edge)
        normal *= np.sign(normal @ (c - a))  # towards the inside
        margins.append(normal @ (com[0:2] - a))
    assert min(margins) > 0.05, f"CoM margin {min(margins):.3f} m"
    # ... and back over the middle of the four feet once the foot is down and shifted back.
    assert ps[-1].base_pos_world[0, 0:2] == pytest.approx(ps[0].base_pos_world[0, 0:2], abs=1e-9)


def test_rows_overlap_consistently_between_ticks():
    planner = StandPlanner(StandPlannerConfig(sway_lateral_m=0.05), get_robot("anymal_c"))
    ps = plans(planner, stand_state("anymal_c"), 0.1)
    for a, b in zip(ps, ps[1:], strict=False):
        np.testing.assert_array_equal(a.base_pos_world[1:], b.base_pos_world[:-1])
        np.testing.assert_array_equal(a.q[1:], b.q[:-1])


def test_reset_recaptures_the_stance():
    planner = StandPlanner(StandPlannerConfig(), get_robot("anymal_b"))
    first = planner.plan(stand_state("anymal_b", k=10))
    moved = stand_state("anymal_b", k=500, yaw_rad=1.0)
    assert planner.plan(moved).foot_pos_world[0] == pytest.approx(first.foot_pos_world[0])
    planner.reset()
    again = planner.plan(moved)
    assert planner.time_s(500) == 0.0
    assert again.foot_pos_world[0] != pytest.approx(first.foot_pos_world[0])
