"""Property tests of the whole-body QP on random states, plans and contact sets.

Every solution must satisfy the floating-base dynamics M qdd + h = S^T tau + J_c^T lambda (M, h,
J_c computed here, independently, with pinocchio), keep each contact force in the friction
pyramid with bounded normal force, keep every torque within its limit, and never produce NaN,
also when the request is infeasible. Where the torque limits make a request infeasible, the
weighted QP trades the stance no-acceleration constraint for a cost (and nothing else).
"""

from __future__ import annotations

import itertools

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from vaeloco.services.wbc.config import WbcConfig
from vaeloco.services.wbc.core import WbcCore
from vaeloco.services.wbc.safety import WbcStatus
from vaeloco.shared.geometry import rotation_matrix_from_quat_wxyz
from vaeloco.shared.messages import Plan, RobotState
from vaeloco.shared.robots import ROBOT_NAMES, get_robot

STANCE_SETS = [s for n in (2, 3, 4) for s in itertools.combinations(range(4), n)]
DYNAMICS_TOL = 1e-6  # N, N*m
FORCE_TOL_N = 1e-5  # solver tolerance on the friction pyramid and normal bounds
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

_CORES: dict[tuple[str, str, bool], WbcCore] = {}


def core_for(robot: str, formulation: str, derated: bool) -> WbcCore:
    """One core per case, reset before each example (exercises warm starts across examples)."""
    key = (robot, formulation, derated)
    if key not in _CORES:
        # 0.5 N*m: most requests become infeasible (only near-passive motions remain feasible).
        limit = 0.5 if derated else None
        _CORES[key] = WbcCore(WbcConfig(robot=robot, formulation=formulation,
                                        torque_limit_nm=limit))
    core = _CORES[key]
    core.reset()
    return core


def bounded(shape: int, low: float, high: float):
    return arrays(np.float64, shape, elements=st.floats(low, high, allow_nan=False))


@st.composite
def scenarios(draw):
    robot_name = draw(st.sampled_from(ROBOT_NAMES))
    robot = get_robot(robot_name)
    pos = np.array([0.0, 0.0, robot.base_height_stand_m]) + draw(bounded(3, -0.1, 0.1))
    rotvec = draw(bounded(3, -0.4, 0.4))
    quat = pin.Quaternion(pin.exp3(rotvec)).coeffs()  # x y z w
    quat_wxyz = np.array([quat[3], quat[0], quat[1], quat[2]])
    state = dict(
        base_pos_world=pos, base_quat_world=quat_wxyz, base_twist_base=draw(bounded(6, -1, 1)),
        q=robot.q_stand + draw(bounded(12, -0.3, 0.3)), qd=draw(bounded(12, -3.0, 3.0)))
    plan = dict(
        horizon=draw(st.integers(1, 20)), stance=draw(st.sampled_from(STANCE_SETS)),
        swing_reference=draw(st.sampled_from(("feet", "joints"))),
        base_offset=draw(bounded(3, -0.05, 0.05)), rot_offset=draw(bounded(3, -0.1, 0.1)),
        twist=draw(bounded(6, -0.5, 0.5)), q_offset=draw(bounded(12, -0.1, 0.1)),
        foot_offset=draw(bounded(12, -0.05, 0.05)), row_shift=draw(st.integers(-2, 25)))
    return robot_name, state, plan


def make_state(robot_name: str, s: dict, k: int = 100) -> RobotState:
    robot = get_robot(robot_name)
    q_pin = robot.pin_configuration(s["base_pos_world"], s["base_quat_world"], s["q"])
    feet_world = robot.foot_positions_world(q_pin)
    rot = rotation_matrix_from_quat_wxyz(s["base_quat_world"])
    feet_base = (feet_world - s["base_pos_world"]) @ rot
    return RobotState(k=k, t=k / 400, seq=k, tau=np.zeros(12), foot_pos_base=feet_base.reshape(12),
                      foot_force_world=np.zeros(12), contact=np.ones(4), **s)


def make_plan(robot_name: str, state: RobotState, p: dict) -> Plan:
    robot = get_robot(robot_name)
    h = p["horizon"]
    rot = rotation_matrix_from_quat_wxyz(state.base_quat_world) @ pin.exp3(p["rot_offset"])
    quat = pin.Quaternion(rot).coeffs()
    feet = robot.foot_positions_world(robot.pin_configuration(
        state.base_pos_world, state.base_quat_world, state.q)).reshape(12) + p["foot_offset"]
    ramp = np.arange(h)[:, None] / 400.0
    contact = np.zeros(4)
    contact[list(p["stance"])] = 1.0
    return Plan(
        k=state.k - p["row_shift"], seq=0, source="expert", swing_reference=p["swing_reference"],
        base_pos_world=state.base_pos_world + p["base_offset"] + ramp * p["twist"][0:3],
        base_quat_world=np.tile([quat[3], quat[0], quat[1], quat[2]], (h, 1)),
        base_twist_base=np.tile(p["twist"], (h, 1)),
        q=state.q + p["q_offset"] + ramp * 0.1, qd=np.full((h, 12), 0.1),
        foot_pos_world=feet + ramp * 0.2, foot_vel_world=np.full((h, 12), 0.2),
        contact=np.tile(contact, (h, 1)))


def standing_plan(robot_name: str, state: RobotState) -> Plan:
    """Hold the state's pose on four feet for 5 rows."""
    return make_plan(robot_name, state, dict(
        horizon=5, stance=(0, 1, 2, 3), swing_reference="feet", base_offset=np.zeros(3),
        rot_offset=np.zeros(3), twist=np.zeros(6), q_offset=np.zeros(12),
        foot_offset=np.zeros(12), row_shift=0))


def independent_dynamics(robot_name: str, state: RobotState, stance: np.ndarray):
    """M, h and the stacked stance-foot Jacobian (LOCAL_WORLD_ALIGNED), computed from scratch."""
    robot = get_robot(robot_name)
    model = robot.pin_model
    data = model.createData()
    q_pin = robot.pin_configuration(state.base_pos_world, state.base_quat_world, state.q)
    v_pin = robot.pin_velocity(state.base_twist_base, state.qd)
    mass = pin.crba(model, data, q_pin)
    mass = np.triu(mass) + np.triu(mass, 1).T
    nle = pin.rnea(model, data, q_pin, v_pin, np.zeros(model.nv))
    pin.computeJointJacobians(model, data, q_pin)
    pin.updateFramePlacements(model, data)
    jac = [pin.getFrameJacobian(model, data, robot.foot_frame_ids[leg], LWA)[0:3]
           for leg in np.flatnonzero(stance)]
    return mass, nle, np.vstack(jac) if jac else np.zeros((0, model.nv))


def assert_command_finite(core: WbcCore, out) -> None:
    cmd = out.command
    for name in ("tau_ff", "q_ref", "qd_ref", "kp", "kd"):
        assert np.isfinite(getattr(cmd, name)).all(), f"{name} not finite: {out.status}"
    assert np.abs(cmd.tau_ff).max() <= core.torque_limit_nm + 1e-12
    assert (cmd.kp >= 0).all() and (cmd.kd >= 0).all()


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenario=scenarios(), formulation=st.sampled_from(("weighted", "hierarchy")),
       derated=st.sampled_from((False, False, False, True)))
def test_every_solution_is_dynamically_consistent_and_within_limits(scenario, formulation,
                                                                      derated):
    robot_name, s, p = scenario
    core = core_for(robot_name, formulation, derated)
    state = make_state(robot_name, s)
    plan = make_plan(robot_name, state, p)
    relaxed_before = core.qp.relaxed_solves
    out = core.step(state, plan)
    relaxed = core.qp.relaxed_solves > relaxed_before
    assert_command_finite(core, out)
    event(f"derated={derated} status={out.status}")  # pytest --hypothesis-show-statistics
    if out.solution is None:
        # Only a failed QP gives no solution; the first failure has no good solution to reuse.
        assert out.status is WbcStatus.DAMPING and out.error
        np.testing.assert_array_equal(out.command.kp, 0.0)
        np.testing.assert_array_equal(out.command.tau_ff, 0.0)
        assert (out.command.kd > 0).all()
        return
    sol = out.solution
    robot = get_robot(robot_name)
    cfg = core.config
    stance = np.zeros(4, dtype=bool)
    stance[list(p["stance"])] = True
    np.testing.assert_array_equal(sol.stance, stance)

    # Dynamics: M qdd + h = S^T tau + J_c^T lambda, all 18 rows.
    mass, nle, jac_c = independent_dynamics(robot_name, state, stance)
    generalized_tau = np.zeros(18)
    generalized_tau[robot.pin_v_idx] = sol.tau_nm
    residual = mass @ sol.qdd + nle - generalized_tau - jac_c.T @ sol.forces_world[stance].ravel()
    assert np.abs(residual).max() < DYNAMICS_TOL, f"dynamics residual {np.abs(residual).max()}"

    # Friction pyramid and normal-force bounds on stance feet, zero force on swing feet.
    f = sol.forces_world
    mu = cfg.friction_mu
    assert np.all(np.abs(f[stance, 0]) <= mu * f[stance, 2] + FORCE_TOL_N)
    assert np.all(np.abs(f[stance, 1]) <= mu * f[stance, 2] + FORCE_TOL_N)
    assert np.all(f[stance, 2] >= cfg.min_normal_force_n - FORCE_TOL_N)
    assert np.all(f[stance, 2] <= cfg.max_normal_force_n + FORCE_TOL_N)
    np.testing.assert_array_equal(f[~stance], 0.0)

    # Torques within the limit, and the command carries exactly them.
    assert np.abs(sol.tau_nm).max() <= core.torque_limit_nm
    np.testing.assert_array_equal(out.command.tau_ff, sol.tau_nm)

    # Stance feet do not accelerate (up to drift damping): J_c qdd + Jdot_c v = -kd v_c; only
    # the fallback of an infeasible tick (torque limits) trades this constraint for a cost.
    if relaxed:
        return
    model = robot.pin_model
    data = model.createData()
    q_pin = robot.pin_configuration(state.base_pos_world, state.base_quat_world, state.q)
    v_pin = robot.pin_velocity(state.base_twist_base, state.qd)
    pin.forwardKinematics(model, data, q_pin, v_pin, sol.qdd)
    pin.updateFramePlacements(model, data)
    for leg in np.flatnonzero(stance):
        fid = robot.foot_frame_ids[leg]
        acc = pin.getFrameClassicalAcceleration(model, data, fid, LWA).linear
        vel = pin.getFrameVelocity(model, data, fid, LWA).linear
        np.testing.assert_allclose(acc, -cfg.gains.contact_drift_kd * vel, atol=1e-5)


@pytest.mark.parametrize("robot_name", ROBOT_NAMES)
def test_non_finite_plan_never_yields_nan(robot_name):
    robot = get_robot(robot_name)
    stand = robot.stand_state()
    s = dict(base_pos_world=stand.base_pos_world, base_quat_world=stand.base_quat_wxyz,
             base_twist_base=np.zeros(6), q=stand.q, qd=np.zeros(12))
    core = WbcCore(WbcConfig(robot=robot_name))
    state = make_state(robot_name, s)
    good = standing_plan(robot_name, state)
    assert core.step(state, good).status is WbcStatus.OK
    bad_pos = good.base_pos_world.copy()
    bad_pos[:, 2] = np.nan
    bad = Plan(**{**{f: getattr(good, f) for f in good.field_specs()}, "base_pos_world": bad_pos})
    statuses = []
    for k in range(101, 101 + 40):
        out = core.step(make_state(robot_name, s, k), bad)
        assert_command_finite(core, out)
        statuses.append(out.status)
    assert statuses[0] is WbcStatus.REUSE and statuses[-1] is WbcStatus.DAMPING


@pytest.mark.parametrize("robot_name", ROBOT_NAMES)
def test_infeasible_stance_falls_back_to_relaxed_contacts(robot_name):
    """Four stance feet whose knees spin at 30 rad/s (a robot thrown about): stopping the feet
    within one tick needs more than the torque limit, so the hard QP is infeasible; the fallback
    still returns a solution that keeps the dynamics, the limits and the friction pyramid."""
    robot = get_robot(robot_name)
    stand = robot.stand_state()
    qd = np.zeros(12)
    qd[2::3] = 30.0  # rad/s, every knee
    s = dict(base_pos_world=stand.base_pos_world, base_quat_world=stand.base_quat_wxyz,
             base_twist_base=np.zeros(6), q=stand.q, qd=qd)
    core = WbcCore(WbcConfig(robot=robot_name))
    state = make_state(robot_name, s)
    plan = standing_plan(robot_name, state)
    out = core.step(state, plan)
    assert core.qp.relaxed_solves == 1, out.status
    assert out.status is WbcStatus.OK and out.solution is not None
    sol = out.solution
    assert np.abs(sol.tau_nm).max() <= core.torque_limit_nm
    stance = np.ones(4, dtype=bool)
    mass, nle, jac_c = independent_dynamics(robot_name, state, stance)
    generalized_tau = np.zeros(18)
    generalized_tau[robot.pin_v_idx] = sol.tau_nm
    residual = mass @ sol.qdd + nle - generalized_tau - jac_c.T @ sol.forces_world.ravel()
    assert np.abs(residual).max() < DYNAMICS_TOL
    f = sol.forces_world
    assert np.all(np.abs(f[:, :2]) <= core.config.friction_mu * f[:, 2:3] + FORCE_TOL_N)
    assert np.all(f[:, 2] >= core.config.min_normal_force_n - FORCE_TOL_N)
