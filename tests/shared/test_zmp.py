"""ZMP tools: formulas on known motions, the support-line distance, and the physics check that
the centroidal ZMP of a simulated walk equals the centre of pressure of its contact forces."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from vaeloco.loops import expert_loop
from vaeloco.shared import zmp
from vaeloco.shared.episodes import EpisodeRecorder
from vaeloco.shared.geometry import feet_world
from vaeloco.shared.robots import get_robot


def test_centroidal_zmp_of_static_accelerating_and_rotating_bodies():
    com = np.array([[0.1, -0.2, 0.5]])
    assert np.allclose(zmp.zmp_from_centroidal(com, np.zeros((1, 3)), 30.0), [[0.1, -0.2]])
    # Accelerating forward at a: the ZMP lies h a / g behind the CoM.
    p = zmp.zmp_from_centroidal(com, np.array([[2.0, 0.0, 0.0]]), 30.0)
    assert np.allclose(p, [[0.1 - 0.5 * 2.0 / zmp.GRAVITY_MPS2, -0.2]])
    # Pitching up (Ldot_y > 0) needs a moment from the ground: ZMP behind; rolling left (Ldot_x
    # > 0) moves it left.
    p = zmp.zmp_from_centroidal(com, np.zeros((1, 3)), 30.0, np.array([[3.0, 6.0, 0.0]]))
    m_g = 30.0 * zmp.GRAVITY_MPS2
    assert np.allclose(p, [[0.1 - 6.0 / m_g, -0.2 + 3.0 / m_g]])


def test_center_of_pressure_and_signed_distance_to_the_support_line():
    feet = np.array([[[0.3, 0.2, 0.0], [0.3, -0.2, 0.0], [-0.3, 0.2, 0.0], [-0.3, -0.2, 0.0]]])
    forces = np.zeros((1, 4, 3))
    forces[0, 0, 2], forces[0, 3, 2] = 100.0, 300.0  # LF and RH carry the robot
    cop = zmp.center_of_pressure(feet, forces)
    assert np.allclose(cop, [[0.3 * 0.25 - 0.3 * 0.75, 0.2 * 0.25 - 0.2 * 0.75]])
    assert np.isnan(zmp.center_of_pressure(feet, np.zeros((1, 4, 3)))).all()
    # On the line of the two loaded feet: distance 0; off it, positive towards the front.
    forward = np.array([[1.0, 0.0]])
    a, b = feet[:, 0, 0:2], feet[:, 3, 0:2]
    assert zmp.signed_distance_to_line(cop, a, b, forward) == pytest.approx(0.0, abs=1e-12)
    ahead = zmp.signed_distance_to_line(np.array([[0.1, 0.0]]), a, b, forward)[0]
    behind = zmp.signed_distance_to_line(np.array([[-0.1, 0.0]]), a, b, forward)[0]
    line_normal_x = 0.4 / np.hypot(0.6, 0.4)  # |n_x| of the LF-RH diagonal
    assert ahead == pytest.approx(0.1 * line_normal_x) and behind == pytest.approx(-ahead)
    # Reversing the line's direction does not change the sign convention.
    assert zmp.signed_distance_to_line(np.array([[0.1, 0.0]]), b, a, forward)[0] == pytest.approx(
        ahead)


def test_support_line_distance_only_in_two_foot_stance():
    feet = np.tile([[0.3, 0.2, 0.0], [0.3, -0.2, 0.0], [-0.3, 0.2, 0.0], [-0.3, -0.2, 0.0]],
                   (4, 1, 1))
    contact = np.array([[1, 1, 1, 1], [0, 1, 1, 0], [1, 0, 0, 1], [1, 1, 0, 1]])
    assert zmp.two_foot_pair(contact).tolist() == [-1, 1, 0, -1]
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (4, 1))
    d = zmp.support_line_distances(np.tile([0.05, 0.0], (4, 1)), feet, contact, quat)
    assert np.isnan(d[[0, 3]]).all()
    assert d[1] > 0 and d[2] > 0  # ahead of both diagonals
    # A robot facing backwards sees the same point behind its lines.
    back = np.tile([0.0, 0.0, 0.0, 1.0], (4, 1))
    assert np.allclose(zmp.support_line_distances(np.tile([0.05, 0.0], (4, 1)), feet, contact,
                                                  back)[1:3], -d[1:3])


def test_zmp_of_a_whole_body_trajectory_accelerating_in_a_straight_line():
    robot = get_robot("anymal_b")
    rate, a = 400.0, 1.5
    t = np.arange(200) / rate
    stand = robot.stand_state()
    base = stand.base_pos_world + np.outer(0.5 * a * t * t, [1.0, 0.0, 0.0])
    twist = np.zeros((len(t), 6))
    twist[:, 0] = a * t
    q = np.tile(stand.q, (len(t), 1))
    p = zmp.zmp_from_trajectory(robot, base, np.tile(stand.base_quat_wxyz, (len(t), 1)), twist,
                                q, np.zeros_like(q), rate)
    q_pin = robot.pin_configuration(base[100], stand.base_quat_wxyz, stand.q)
    com = pin.centerOfMass(robot.pin_model, robot.pin_model.createData(), q_pin)
    assert p[100, 0] == pytest.approx(com[0] - com[2] * a / zmp.GRAVITY_MPS2, abs=1e-6)
    assert p[100, 1] == pytest.approx(com[1], abs=1e-9)


def test_centroidal_zmp_of_a_simulated_walk_is_its_centre_of_pressure():
    """Physics: with the feet the only contacts, the ZMP from the measured motion (centroidal
    dynamics, pinocchio) equals the CoP of the measured contact forces."""
    loop = expert_loop("anymal_b", seed=3)
    gait = loop.planner.config.gait(0.3, 0.1, 0.2)
    recorder = EpisodeRecorder()
    for _ in range(800):
        tick = loop.step(gait)
        state, plan = tick.state, tick.plan
        recorder.add(state, planned_contact=plan.contact[0])
    ep = recorder.episode()
    robot = get_robot("anymal_b")
    centroidal = zmp.zmp_from_trajectory(robot, ep["base_pos_world"], ep["base_quat_world"],
                                         ep["base_twist_base"], ep["q"], ep["qd"], 400.0)
    feet = feet_world(ep["base_pos_world"], ep["base_quat_world"],
                                     ep["foot_pos_base"])
    cop = zmp.center_of_pressure(feet, ep["foot_force_world"])
    walking = np.arange(len(cop)) > 200
    error = np.linalg.norm(centroidal - cop, axis=1)[walking]
    assert np.nanmedian(error) < 0.002
    # And in two-foot stance it lies on the support line; without the angular momentum term
    # (a CoM-only model) it does not.
    d = zmp.support_line_distances(centroidal, feet, ep["planned_contact"],
                                   ep["base_quat_world"])[walking]
    com_only = zmp.zmp_from_trajectory(robot, ep["base_pos_world"], ep["base_quat_world"],
                                       ep["base_twist_base"], ep["q"], ep["qd"], 400.0,
                                       include_angular_momentum=False)
    d_com = zmp.support_line_distances(com_only, feet, ep["planned_contact"],
                                       ep["base_quat_world"])[walking]
    assert np.isfinite(d).sum() > 200
    assert np.nanpercentile(np.abs(d), 95) < 0.003
    assert np.nanpercentile(np.abs(d_com), 95) > np.nanpercentile(np.abs(d), 95)
