"""Tests of vaeloco.shared.robots: pinocchio and MuJoCo must describe the same robot, through the
canonical joint order and the project's state conventions."""

from __future__ import annotations

import functools
import math

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from vaeloco.shared.geometry import rotation_matrix_from_quat_wxyz
from vaeloco.shared.robots import (
    CANONICAL_JOINT_NAMES,
    FOOT_CENTER_NAMES,
    FOOT_GEOM_NAMES,
    LEGS,
    NUM_JOINTS,
    ROBOT_NAMES,
    CanonicalState,
    MjIndices,
    Robot,
    canonical_to_mj,
    canonical_to_mj_ctrl,
    get_robot,
    mj_indices,
    mj_state_to_canonical,
)

KNOWN_MASS_KG = {"anymal_b": 30.48, "anymal_c": 52.13}
POS_TOL_M = 1e-6
HYPOTHESIS = settings(max_examples=40, deadline=None)

robot_names = pytest.mark.parametrize("name", ROBOT_NAMES)


@functools.cache
def _setup(name: str) -> tuple[Robot, mujoco.MjModel, MjIndices]:
    robot = get_robot(name)
    model = robot.make_mj_model()
    return robot, model, mj_indices(model)


def _quat(values: list[float]) -> np.ndarray:
    quat = np.array(values)
    return quat / np.linalg.norm(quat)


_unit = st.floats(-1.0, 1.0, allow_nan=False)
_quats = st.lists(_unit, min_size=4, max_size=4).filter(lambda v: np.linalg.norm(v) > 0.1)


@st.composite
def states(draw: st.DrawFn) -> CanonicalState:
    """Random base pose / twist and joint state, all in canonical conventions."""
    floats = functools.partial(arrays, np.float64)
    return CanonicalState(
        base_pos_world=draw(floats(3, elements=st.floats(-2.0, 2.0))),
        base_quat_wxyz=_quat(draw(_quats)),
        base_twist_base=draw(floats(6, elements=st.floats(-3.0, 3.0))),
        q=draw(floats(NUM_JOINTS, elements=st.floats(-math.pi, math.pi))),
        qd=draw(floats(NUM_JOINTS, elements=st.floats(-10.0, 10.0))),
    )


def _mj_forward(model: mujoco.MjModel, idx: MjIndices, state: CanonicalState) -> mujoco.MjData:
    data = mujoco.MjData(model)
    canonical_to_mj(idx, state, data.qpos, data.qvel)
    mujoco.mj_forward(model, data)
    return data


def _pin_q_v(robot: Robot, state: CanonicalState) -> tuple[np.ndarray, np.ndarray]:
    q_pin = robot.pin_configuration(state.base_pos_world, state.base_quat_wxyz, state.q)
    return q_pin, robot.pin_velocity(state.base_twist_base, state.qd)


def _velocity_map(robot: Robot, idx: MjIndices, state: CanonicalState) -> np.ndarray:
    """T (nv x nv) with qvel_mujoco = T @ v_pinocchio."""
    T = np.zeros((robot.pin_model.nv, robot.pin_model.nv))
    T[idx.base_dof_adr : idx.base_dof_adr + 3, 0:3] = rotation_matrix_from_quat_wxyz(
        state.base_quat_wxyz
    )
    T[idx.base_dof_adr + 3 : idx.base_dof_adr + 6, 3:6] = np.eye(3)
    T[idx.dof_idx, robot.pin_v_idx] = 1.0
    return T


# ---------------------------------------------------------------------------- registry


def test_canonical_joint_names() -> None:
    assert CANONICAL_JOINT_NAMES[:4] == ("LF_HAA", "LF_HFE", "LF_KFE", "RF_HAA")
    assert CANONICAL_JOINT_NAMES[-1] == "RH_KFE"
    assert len(set(CANONICAL_JOINT_NAMES)) == NUM_JOINTS == 12


def test_unknown_robot_lists_valid_names() -> None:
    with pytest.raises(ValueError, match="anymal_b, anymal_c"):
        get_robot("spot")


@robot_names
def test_get_robot_is_cached_and_has_paper_torque_limit(name: str) -> None:
    assert get_robot(name) is get_robot(name)
    assert get_robot(name).torque_limit_nm == {"anymal_b": 40.0, "anymal_c": 80.0}[name]
    assert get_robot(name).urdf_path.is_file()


# ---------------------------------------------------------------------------- (3) joint order


@robot_names
def test_canonical_order_maps_to_same_names_in_both_libraries(name: str) -> None:
    robot, model, idx = _setup(name)
    pin_model = robot.pin_model
    pin_name_of_q = {pin_model.idx_qs[j]: pin_model.names[j] for j in range(2, pin_model.njoints)}
    pin_name_of_v = {pin_model.idx_vs[j]: pin_model.names[j] for j in range(2, pin_model.njoints)}
    for i, joint_name in enumerate(CANONICAL_JOINT_NAMES):
        assert pin_name_of_q[robot.pin_q_idx[i]] == joint_name
        assert pin_name_of_v[robot.pin_v_idx[i]] == joint_name
        mj_joint = [j for j in range(model.njnt) if model.jnt_qposadr[j] == idx.qpos_idx[i]]
        assert mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, mj_joint[0]) == joint_name
        assert model.dof_jntid[idx.dof_idx[i]] == mj_joint[0]
        assert model.actuator_trnid[idx.actuator_ids[i], 0] == mj_joint[0]
        assert mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, idx.actuator_ids[i]) == (
            joint_name
        )
    # The map is not the identity for pinocchio (it orders legs LF, LH, RF, RH).
    assert list(robot.pin_q_idx) != sorted(robot.pin_q_idx)
    for leg, fid, gid, sid in zip(
        LEGS, robot.foot_frame_ids, idx.foot_geom_ids, idx.foot_site_ids, strict=True
    ):
        assert pin_model.frames[fid].name == f"{leg}_FOOT_CENTER"
        assert mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, gid) == f"{leg}_FOOT_SPHERE"
        assert mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SITE, sid) == f"{leg}_FOOT_CENTER"
    assert FOOT_CENTER_NAMES[0] == "LF_FOOT_CENTER" and FOOT_GEOM_NAMES[3] == "RH_FOOT_SPHERE"


@robot_names
def test_ctrl_mapping_drives_the_named_joint(name: str) -> None:
    robot, model, idx = _setup(name)
    for i, joint_name in enumerate(CANONICAL_JOINT_NAMES):
        data = mujoco.MjData(model)
        tau = np.zeros(NUM_JOINTS)
        tau[i] = 7.0
        canonical_to_mj_ctrl(idx, tau, data.ctrl)
        mujoco.mj_forward(model, data)
        dof = model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint_name)]
        expected = np.zeros(model.nv)
        expected[dof] = 7.0
        np.testing.assert_allclose(data.qfrc_actuator, expected, atol=1e-12)


# ---------------------------------------------------------------------------- (1) kinematics


@robot_names
@HYPOTHESIS
@given(state=states())
def test_foot_positions_agree(name: str, state: CanonicalState) -> None:
    robot, model, idx = _setup(name)
    data = _mj_forward(model, idx, state)
    q_pin, _ = _pin_q_v(robot, state)
    feet_pin_world = robot.foot_positions_world(q_pin)
    np.testing.assert_allclose(data.site_xpos[idx.foot_site_ids], feet_pin_world, atol=POS_TOL_M)
    np.testing.assert_allclose(data.geom_xpos[idx.foot_geom_ids], feet_pin_world, atol=POS_TOL_M)
    np.testing.assert_allclose(data.xpos[idx.base_body_id], state.base_pos_world, atol=1e-12)


@robot_names
def test_feet_on_their_named_side(name: str) -> None:
    robot = get_robot(name)
    stand = robot.stand_state()
    feet_world = robot.foot_positions_world(
        robot.pin_configuration(stand.base_pos_world, stand.base_quat_wxyz, stand.q)
    )
    signs = {"LF": (1, 1), "RF": (1, -1), "LH": (-1, 1), "RH": (-1, -1)}
    for leg, foot in zip(LEGS, feet_world, strict=True):
        assert np.sign(foot[0]) == signs[leg][0] and np.sign(foot[1]) == signs[leg][1], leg


# ---------------------------------------------------------------------------- (2) inertia


@robot_names
def test_masses_agree(name: str) -> None:
    robot, model, _ = _setup(name)
    mj_mass_kg = float(model.body_mass.sum())
    assert mj_mass_kg == pytest.approx(robot.mass_kg, rel=1e-6)
    assert robot.mass_kg == pytest.approx(KNOWN_MASS_KG[name], abs=0.01)


@robot_names
@HYPOTHESIS
@given(state=states())
def test_mass_matrix_and_gravity_agree(name: str, state: CanonicalState) -> None:
    """Kinetic energy and gravity forces are the same: M_pin = T' M_mj T, g_pin = T' g_mj."""
    robot, model, idx = _setup(name)
    at_rest = CanonicalState(
        state.base_pos_world, state.base_quat_wxyz, np.zeros(6), state.q, np.zeros(NUM_JOINTS)
    )
    data = _mj_forward(model, idx, at_rest)
    mass_mj = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass_mj)
    q_pin, _ = _pin_q_v(robot, at_rest)
    pin_data = robot.pin_model.createData()
    mass_pin = pin.crba(robot.pin_model, pin_data, q_pin)
    mass_pin = np.triu(mass_pin) + np.triu(mass_pin, 1).T
    gravity_pin = pin.computeGeneralizedGravity(robot.pin_model, pin_data, q_pin)
    T = _velocity_map(robot, idx, at_rest)
    np.testing.assert_allclose(T.T @ mass_mj @ T, mass_pin, atol=1e-9)
    np.testing.assert_allclose(T.T @ data.qfrc_bias, gravity_pin, atol=1e-8)


# ---------------------------------------------------------------------------- (4) standing pose


@robot_names
def test_standing_pose_puts_feet_on_ground(name: str) -> None:
    robot, model, idx = _setup(name)
    stand = robot.stand_state()
    assert robot.base_height_stand_m > 0.4
    q_pin, _ = _pin_q_v(robot, stand)
    np.testing.assert_allclose(
        robot.foot_positions_world(q_pin)[:, 2], robot.foot_radius_m, atol=POS_TOL_M
    )
    data = _mj_forward(model, idx, stand)
    np.testing.assert_allclose(model.geom_size[idx.foot_geom_ids, 0], robot.foot_radius_m)
    np.testing.assert_allclose(
        data.geom_xpos[idx.foot_geom_ids, 2], robot.foot_radius_m, atol=POS_TOL_M
    )
    # Only the feet touch the ground: every other robot geom is clear of it.
    for geom in range(model.ngeom):
        if geom == idx.ground_geom_id:
            continue
        distance_m = mujoco.mj_geomDistance(model, data, geom, idx.ground_geom_id, 0.1, None)
        if geom in idx.foot_geom_ids:
            assert abs(distance_m) < POS_TOL_M
        else:
            assert distance_m > 1e-3, mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, geom)


@robot_names
def test_standing_knees_point_inwards(name: str) -> None:
    """X configuration: front knees behind their hip joint, hind knees in front of it."""
    robot = get_robot(name)
    model = robot.pin_model
    data = model.createData()
    pin.forwardKinematics(
        model, data, robot.pin_configuration([0, 0, 0], [1, 0, 0, 0], robot.q_stand)
    )
    for leg in LEGS:
        hip_x = data.oMi[model.getJointId(f"{leg}_HFE")].translation[0]
        knee_x = data.oMi[model.getJointId(f"{leg}_KFE")].translation[0]
        assert (knee_x < hip_x) if leg.endswith("F") else (knee_x > hip_x), leg


@robot_names
def test_pd_stand_holds_in_mujoco(name: str) -> None:
    """A stiff joint PD at q_stand (torques clipped at the limit) keeps the robot up for 0.5 s,
    touching the ground with its feet only, without the feet creeping."""
    robot, model, idx = _setup(name)
    data = mujoco.MjData(model)
    canonical_to_mj(idx, robot.stand_state(), data.qpos, data.qvel)
    feet_xy_m = {}
    for step in range(int(0.5 / model.opt.timestep) + 1):
        if step in (int(0.25 / model.opt.timestep), int(0.5 / model.opt.timestep)):
            feet_xy_m[step] = data.site_xpos[idx.foot_site_ids, :2].copy()
        state = mj_state_to_canonical(idx, data.qpos, data.qvel)
        tau = 200.0 * (robot.q_stand - state.q) - 5.0 * state.qd
        tau = np.clip(tau, -robot.torque_limit_nm, robot.torque_limit_nm)
        canonical_to_mj_ctrl(idx, tau, data.ctrl)
        mujoco.mj_step(model, data)
    state = mj_state_to_canonical(idx, data.qpos, data.qvel)
    assert abs(state.base_pos_world[2] - robot.base_height_stand_m) < 0.03
    assert abs(state.base_quat_wxyz[0]) > 0.999
    assert data.ncon >= 4
    touching = set(data.contact.geom[: data.ncon].ravel()) - {idx.ground_geom_id}
    assert touching <= set(idx.foot_geom_ids)
    slide_m = np.linalg.norm(np.subtract(*feet_xy_m.values()), axis=1)
    assert slide_m.max() < 1e-3


@robot_names
def test_only_the_feet_touch_the_ground_in_loaded_tilted_stances(name: str) -> None:
    """With the base pitched / rolled and the knees bent or stretched, the robot lowered until its
    lowest foot sinks 5 mm into the ground (a loaded stance): MuJoCo's collision detection finds
    foot-sphere contacts only. ANYmal B's shank cylinder used to reach 23 mm past its foot centre
    and graze the ground like this."""
    robot, model, idx = _setup(name)
    data = mujoco.MjData(model)
    stand = robot.stand_state()
    checked = 0
    for pitch in np.radians([-30.0, -15.0, 0.0, 15.0, 30.0]):
        for roll in np.radians([-20.0, 0.0, 20.0]):
            for knee in (-0.4, 0.0, 0.4):  # rad added to the knee bend
                q = stand.q.copy()
                q[2::3] += knee * np.sign(robot.q_stand[2::3])
                cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
                cr, sr = np.cos(roll / 2), np.sin(roll / 2)
                quat = np.array([cp * cr, cp * sr, sp * cr, -sp * sr])
                state = CanonicalState(np.array([0.0, 0.0, 1.0]), quat, np.zeros(6), q,
                                       np.zeros(NUM_JOINTS))
                canonical_to_mj(idx, state, data.qpos, data.qvel)
                mujoco.mj_kinematics(model, data)
                lowest_m = (data.site_xpos[idx.foot_site_ids, 2] - robot.foot_radius_m).min()
                state.base_pos_world[2] -= lowest_m + 0.005
                canonical_to_mj(idx, state, data.qpos, data.qvel)
                mujoco.mj_forward(model, data)
                geoms = set(data.contact.geom[: data.ncon].ravel()) - {idx.ground_geom_id}
                assert geoms, "the lowest foot should touch"
                others = geoms - set(idx.foot_geom_ids)
                names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, model.geom_bodyid[g])
                         for g in others]
                assert not others, (f"pitch {pitch:.2f} roll {roll:.2f} knee {knee:+.1f}: "
                                    f"{names} touch the ground")
                checked += 1
    assert checked == 45


# ---------------------------------------------------------------------------- (5) sim options


@robot_names
def test_mj_model_options(name: str) -> None:
    robot, model, idx = _setup(name)
    assert model.opt.timestep == 0.0005 <= 1e-3
    np.testing.assert_allclose(model.opt.gravity, [0.0, 0.0, -9.81])
    assert model.geom_friction[idx.ground_geom_id, 0] == 0.8
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC and model.opt.impratio == 100.0
    assert model.nu == NUM_JOINTS
    assert not model.actuator_ctrllimited.any() and not model.actuator_forcelimited.any()
    assert not model.jnt_actfrclimited.any()
    np.testing.assert_array_equal(model.actuator_gear[:, 0], 1.0)
    np.testing.assert_array_equal(model.dof_damping, 0.0)
    np.testing.assert_array_equal(model.dof_armature, 0.0)
    np.testing.assert_array_equal(model.dof_frictionloss, 0.0)
    custom = robot.make_mj_model(timestep_s=0.001, ground_friction=0.5)
    assert custom.opt.timestep == 0.001
    for bad_timestep_s in (0.002, 0.0):
        with pytest.raises(ValueError):
            robot.make_mj_model(timestep_s=bad_timestep_s)


@robot_names
def test_contacts_use_ground_friction_and_no_self_collision(name: str) -> None:
    robot, _, _ = _setup(name)
    model = robot.make_mj_model(ground_friction=0.5)
    idx = mj_indices(model)
    stand = robot.stand_state()
    sunk = CanonicalState(
        stand.base_pos_world - [0.0, 0.0, 0.002],
        stand.base_quat_wxyz,
        np.zeros(6),
        stand.q,
        np.zeros(NUM_JOINTS),
    )
    data = _mj_forward(model, idx, sunk)
    assert data.ncon == 4
    for i in range(data.ncon):
        assert idx.ground_geom_id in data.contact.geom[i]
        assert data.contact.friction[i][0] == pytest.approx(0.5)
    robot_geoms = [g for g in range(model.ngeom) if g != idx.ground_geom_id]
    ground = idx.ground_geom_id
    for g in robot_geoms:
        assert model.geom_contype[g] & model.geom_conaffinity[ground]  # touches the ground
        for h in robot_geoms:
            assert not model.geom_contype[g] & model.geom_conaffinity[h]  # never itself
    bodies_with_geoms = {
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b)
        for b in model.geom_bodyid[robot_geoms]
    }
    for leg in LEGS:
        assert {f"{leg}_THIGH", f"{leg}_SHANK"} <= bodies_with_geoms
    assert "base" in bodies_with_geoms


# ---------------------------------------------------------------------------- (6) velocities


@robot_names
@HYPOTHESIS
@given(state=states())
def test_state_round_trips(name: str, state: CanonicalState) -> None:
    robot, model, idx = _setup(name)
    qpos, qvel = np.zeros(model.nq), np.zeros(model.nv)
    canonical_to_mj(idx, state, qpos, qvel)
    for back in (
        mj_state_to_canonical(idx, qpos, qvel),
        robot.pin_to_canonical(*_pin_q_v(robot, state)),
    ):
        np.testing.assert_allclose(back.base_pos_world, state.base_pos_world, atol=1e-12)
        np.testing.assert_allclose(back.base_quat_wxyz, state.base_quat_wxyz, atol=1e-12)
        np.testing.assert_allclose(back.base_twist_base, state.base_twist_base, atol=1e-12)
        np.testing.assert_allclose(back.q, state.q, atol=0)
        np.testing.assert_allclose(back.qd, state.qd, atol=0)


@robot_names
@HYPOTHESIS
@given(state=states())
def test_base_and_foot_velocities_agree(name: str, state: CanonicalState) -> None:
    robot, model, idx = _setup(name)
    data = _mj_forward(model, idx, state)

    # MuJoCo's own view of the base twist in the base frame ([angular, linear], body origin).
    base_vel_local = np.zeros(6)
    mujoco.mj_objectVelocity(
        model, data, mujoco.mjtObj.mjOBJ_XBODY, idx.base_body_id, base_vel_local, 1
    )
    np.testing.assert_allclose(base_vel_local[3:], state.base_twist_base[:3], atol=1e-9)
    np.testing.assert_allclose(base_vel_local[:3], state.base_twist_base[3:], atol=1e-9)

    q_pin, v_pin = _pin_q_v(robot, state)
    pin_data = robot.pin_model.createData()
    pin.computeJointJacobians(robot.pin_model, pin_data, q_pin)
    pin.updateFramePlacements(robot.pin_model, pin_data)
    for leg_i, (fid, sid) in enumerate(zip(robot.foot_frame_ids, idx.foot_site_ids, strict=True)):
        jac_pin = pin.getFrameJacobian(
            robot.pin_model, pin_data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        foot_vel_pin_world = jac_pin[:3] @ v_pin
        jac_mj = np.zeros((3, model.nv))
        mujoco.mj_jacSite(model, data, jac_mj, None, sid)
        np.testing.assert_allclose(jac_mj @ data.qvel, foot_vel_pin_world, atol=1e-9)

        # Finite differences of MuJoCo's own kinematics along qvel.
        h_s = 1e-6
        positions = []
        for sign in (-1.0, 1.0):
            fd = mujoco.MjData(model)
            fd.qpos[:] = data.qpos
            mujoco.mj_integratePos(model, fd.qpos, data.qvel, sign * h_s)
            mujoco.mj_kinematics(model, fd)
            positions.append(fd.site_xpos[sid].copy())
        foot_vel_fd_world = (positions[1] - positions[0]) / (2 * h_s)
        np.testing.assert_allclose(
            foot_vel_fd_world, foot_vel_pin_world, atol=1e-5, err_msg=LEGS[leg_i]
        )


def test_rotations_and_feet_in_world_for_a_batch_equal_those_one_at_a_time():
    from vaeloco.shared.geometry import feet_world

    rng = np.random.default_rng(3)
    quats = rng.normal(size=(7, 4)) * rng.uniform(0.5, 2.0, size=(7, 1))  # not normalised
    batch = rotation_matrix_from_quat_wxyz(quats)
    assert batch.shape == (7, 3, 3)
    for quat, rotation in zip(quats, batch, strict=True):
        single = rotation_matrix_from_quat_wxyz(quat)
        np.testing.assert_allclose(rotation, single, atol=1e-12)
        np.testing.assert_allclose(single @ single.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(single) == pytest.approx(1.0)
    base_pos = rng.normal(size=(7, 3))
    feet_base = rng.normal(size=(7, 12))
    feet = feet_world(base_pos, quats, feet_base)
    for i in range(7):
        expected = base_pos[i] + feet_base[i].reshape(4, 3) @ batch[i].T
        np.testing.assert_allclose(feet[i], expected, atol=1e-12)
