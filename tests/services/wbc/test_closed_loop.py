"""Closed loop in one process, lockstep: SimCore + StandPlanner + WbcCore, both robots
(:func:`vaeloco.loops.stand_loop`).

Errors are measured from the sim's RobotState against the plan's reference of the same tick.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
import pytest

from vaeloco.loops import stand_loop
from vaeloco.services.planner.stand import StandPlanner, StandPlannerConfig
from vaeloco.services.sim.core import SimConfig, SimCore
from vaeloco.services.wbc.config import WbcConfig
from vaeloco.services.wbc.core import WbcCore
from vaeloco.services.wbc.safety import WbcStatus
from vaeloco.shared.clock import TICK_S, ticks_in
from vaeloco.shared.geometry import rotation_matrix_from_quat_wxyz, yaw_of
from vaeloco.shared.messages import GaitParams, Plan, RobotState
from vaeloco.shared.robots import LEGS, ROBOT_NAMES, get_robot

DEG = math.pi / 180.0


@dataclass
class Trace:
    """What was measured (sim RobotState) against what was planned (row 0 of each tick's plan)."""

    t_s: list[float] = field(default_factory=list)
    base_pos_world: list[np.ndarray] = field(default_factory=list)
    base_pos_ref_world: list[np.ndarray] = field(default_factory=list)
    rot_error_rad: list[float] = field(default_factory=list)  # |log3(R_ref^T R)|
    yaw_rad: list[float] = field(default_factory=list)
    feet_world: list[np.ndarray] = field(default_factory=list)  # (4, 3) measured
    contact: list[np.ndarray] = field(default_factory=list)
    status: list[str] = field(default_factory=list)
    non_foot_contacts: int = 0

    def arrays(self) -> dict[str, np.ndarray]:
        return {name: np.array(getattr(self, name)) for name in (
            "t_s", "base_pos_world", "base_pos_ref_world", "rot_error_rad", "yaw_rad",
            "feet_world", "contact")}

    def record(self, state: RobotState, plan: Plan, status: str) -> None:
        rot = rotation_matrix_from_quat_wxyz(state.base_quat_world)
        rot_ref = rotation_matrix_from_quat_wxyz(plan.base_quat_world[0])
        self.t_s.append(state.t)
        self.base_pos_world.append(np.array(state.base_pos_world))
        self.base_pos_ref_world.append(np.array(plan.base_pos_world[0]))
        self.rot_error_rad.append(float(np.linalg.norm(pin.log3(rot_ref.T @ rot))))
        self.yaw_rad.append(yaw_of(rot))
        self.feet_world.append(state.base_pos_world + state.foot_pos_base.reshape(4, 3) @ rot.T)
        self.contact.append(np.array(state.contact))
        self.status.append(status)


class FilteredPlanner:
    """A planner whose plans are changed on their way to the WBC."""

    def __init__(self, planner: StandPlanner, plan_filter: Callable[[Plan], Plan]) -> None:
        self.planner, self.plan_filter = planner, plan_filter

    def plan(self, state: RobotState, gait: GaitParams | None = None) -> Plan:
        return self.plan_filter(self.planner.plan(state, gait))


def run_stand(robot: str, seconds: float, planner_config: StandPlannerConfig | None = None,
              plan_filter: Callable[[Plan], Plan] | None = None) -> Trace:
    """Run the stand planner + WBC on the sim for ``seconds``; the trace of every tick."""
    loop = stand_loop(robot, planner_config)
    if plan_filter is not None:
        loop.planner = FilteredPlanner(loop.planner, plan_filter)
    trace = Trace()
    for _ in range(ticks_in(seconds)):
        tick = loop.step()
        trace.record(tick.state, tick.plan, str(tick.output.status))
        trace.non_foot_contacts += bool(loop.sim.backend.non_foot_ground_contacts())
    return trace


def assert_finite(cmd) -> None:
    for name in ("tau_ff", "q_ref", "qd_ref", "kp", "kd"):
        assert np.isfinite(getattr(cmd, name)).all(), name


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_stands_10_s_within_1_cm_and_1_deg(robot):
    tr = run_stand(robot, 10.0).arrays()
    settled = tr["t_s"] > 1.0
    height_error = np.abs(tr["base_pos_world"][settled, 2] - tr["base_pos_ref_world"][settled, 2])
    rot_error = tr["rot_error_rad"][settled]
    print(f"{robot} stand: height error max {1e3 * height_error.max():.2f} mm, "
          f"orientation error max {rot_error.max() / DEG:.3f} deg")
    assert height_error.max() < 0.01
    assert rot_error.max() < 1.0 * DEG
    assert tr["contact"][settled].min() == 1.0


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_sway_5_cm_10_deg_at_half_hz_is_tracked(robot):
    config = StandPlannerConfig(sway_lateral_m=0.05, sway_yaw_rad=10 * DEG, sway_frequency_hz=0.5)
    tr = run_stand(robot, 5.0, config).arrays()
    window = tr["t_s"] > 1.0  # two full periods after the fade-in
    pos_error = np.linalg.norm(tr["base_pos_world"] - tr["base_pos_ref_world"], axis=1)[window]
    rms_pos = float(np.sqrt(np.mean(pos_error**2)))
    rms_rot = float(np.sqrt(np.mean(tr["rot_error_rad"][window] ** 2)))
    print(f"{robot} sway: position RMS {1e3 * rms_pos:.2f} mm, orientation RMS "
          f"{rms_rot / DEG:.3f} deg")
    assert rms_pos < 0.01
    assert rms_rot < 1.0 * DEG
    # It really swayed (a robot standing still would fail these).
    assert np.ptp(tr["base_pos_world"][window, 1]) > 0.095
    assert np.ptp(tr["yaw_rad"][window]) > 19.0 * DEG
    assert tr["contact"][window].min() == 1.0


# Each robot lifts a front and a hind foot on opposite sides (the four legs across the two).
@pytest.mark.parametrize(("robot", "leg"), [("anymal_b", "LF"), ("anymal_b", "RH"),
                                           ("anymal_c", "RF"), ("anymal_c", "LH")])
def test_stands_on_three_legs_with_the_fourth_foot_10_cm_up_for_5_s(robot, leg):
    config = StandPlannerConfig(lift_leg=leg, lift_height_m=0.10, lift_start_s=0.5,
                                shift_duration_s=1.5, rise_duration_s=1.0)
    t_up = config.lift_start_s + config.shift_duration_s + config.rise_duration_s
    trace = run_stand(robot, t_up + 5.0, config)
    tr = trace.arrays()
    lifted = LEGS.index(leg)
    others = [i for i in range(4) if i != lifted]
    lift_height = tr["feet_world"][:, lifted, 2] - tr["feet_world"][0, lifted, 2]
    up = tr["t_s"] >= t_up
    print(f"{robot} {leg} up: lifted foot {lift_height[up].min():.4f}..{lift_height[up].max():.4f}"
          f" m, base height min {tr['base_pos_world'][:, 2].min():.3f} m")
    assert tr["base_pos_world"][:, 2].min() > 0.35
    assert trace.non_foot_contacts == 0
    assert np.all(np.abs(lift_height[up] - 0.10) < 0.01)
    assert tr["contact"][up][:, lifted].max() == 0.0
    assert tr["contact"][tr["t_s"] > 0.1][:, others].min() == 1.0
    assert set(trace.status) == {"ok"}


def test_lifted_foot_tracks_the_forward_kinematics_of_a_joints_plan():
    """swing_reference "joints" (what the VAE sends): the feet in the plan are ignored."""
    config = StandPlannerConfig(lift_leg="RF", lift_start_s=0.5, shift_duration_s=1.5,
                                rise_duration_s=1.0)

    def joints_only(plan: Plan) -> Plan:
        fields = {f: getattr(plan, f) for f in plan.field_specs()}
        return Plan(**{**fields, "swing_reference": "joints",
                       "foot_pos_world": np.zeros_like(plan.foot_pos_world),
                       "foot_vel_world": np.zeros_like(plan.foot_vel_world)})

    trace = run_stand("anymal_c", 4.0, config, plan_filter=joints_only)
    tr = trace.arrays()
    lifted = LEGS.index("RF")
    lift_height = tr["feet_world"][:, lifted, 2] - tr["feet_world"][0, lifted, 2]
    up = tr["t_s"] >= 3.0
    assert np.all(np.abs(lift_height[up] - 0.10) < 0.005)
    assert set(trace.status) == {"ok"} and trace.non_foot_contacts == 0


# ------------------------------------------------------------------------------ safety


def _loop(robot: str, planner_config: StandPlannerConfig | None = None):
    sim = SimCore(SimConfig(robot=robot))
    planner = StandPlanner(planner_config or StandPlannerConfig(), get_robot(robot))
    return sim, planner, WbcCore(WbcConfig(robot=robot))


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_stale_plan_holds_the_stance_then_resumes(robot):
    sim, planner, wbc = _loop(robot, StandPlannerConfig(sway_lateral_m=0.05,
                                                        sway_yaw_rad=10 * DEG))
    state = sim.state
    for _ in range(400):  # 1 s of swaying, the plan arriving every tick
        plan = planner.plan(state)
        out = wbc.step(state, plan, plan_received_t_s=state.t)
        sim.accept_command(out.command)
        state, _ = sim.step()
    last_plan, received_t_s = plan, state.t - TICK_S
    statuses, errors, positions, yaws = [], [], [], []
    for _ in range(800):  # 2 s without a new plan
        out = wbc.step(state, last_plan, plan_received_t_s=received_t_s)
        assert_finite(out.command)
        statuses.append(out.status)
        errors.append(out.error)
        positions.append(state.base_pos_world.copy())
        q = state.base_quat_world
        yaws.append(math.atan2(2 * (q[0] * q[3] + q[1] * q[2]), 1 - 2 * (q[2] ** 2 + q[3] ** 2)))
        assert state.contact.min() == 1.0
        sim.accept_command(out.command)
        state, _ = sim.step()
    first_hold = statuses.index(WbcStatus.HOLD)
    assert 7 <= first_hold <= 9, "a plan older than 20 ms (8 ticks) is stale"
    assert all(s is WbcStatus.OK for s in statuses[:first_hold])
    assert all(s is WbcStatus.HOLD for s in statuses[first_hold:])
    assert "stale" in errors[first_hold]
    assert all(e is None for e in errors[first_hold + 1:]), "error only on the change into hold"
    held = np.array(positions[first_hold:])
    drift = np.linalg.norm(held - held[0], axis=1).max()
    yaw_drift = np.abs(np.array(yaws[first_hold:]) - yaws[first_hold]).max()
    print(f"{robot} hold: drift {1e3 * drift:.2f} mm, yaw drift {yaw_drift / DEG:.3f} deg")
    assert drift < 0.01 and yaw_drift < 1.0 * DEG
    # A fresh plan again: back to tracking.
    out = wbc.step(state, planner.plan(state), plan_received_t_s=state.t)
    assert out.status is WbcStatus.OK


def test_no_plan_at_all_holds_the_initial_stance():
    sim = SimCore(SimConfig(robot="anymal_b"))
    wbc = WbcCore(WbcConfig(robot="anymal_b"))
    state = sim.state
    outs = []
    for _ in range(400):
        out = wbc.step(state, None)
        outs.append(out)
        sim.accept_command(out.command)
        state, _ = sim.step()
    assert outs[0].status is WbcStatus.HOLD and "no plan" in outs[0].error
    assert all(o.status is WbcStatus.HOLD and o.error is None for o in outs[1:])
    assert abs(state.base_pos_world[2] - get_robot("anymal_b").base_height_stand_m) < 0.01


def _run_until_failure(robot: str, fail) -> tuple[list, np.ndarray, WbcCore, SimCore, Plan]:
    """1 s of standing, then ``fail(wbc, plan) -> plan`` each tick for 0.25 s."""
    sim, planner, wbc = _loop(robot)
    state = sim.state
    for _ in range(400):
        out = wbc.step(state, planner.plan(state))
        sim.accept_command(out.command)
        state, _ = sim.step()
    last_good_tau = out.solution.tau_nm.copy()
    outs = []
    for _ in range(100):
        out = wbc.step(state, fail(wbc, planner.plan(state)))
        outs.append(out)
        assert_finite(out.command)
        sim.accept_command(out.command)
        state, _ = sim.step()
    return outs, last_good_tau, wbc, sim, planner.plan(state)


def _assert_reuse_then_damping(outs, wbc: WbcCore) -> int:
    statuses = [o.status for o in outs]
    n_reuse = statuses.index(WbcStatus.DAMPING)
    assert n_reuse >= 1 and all(s is WbcStatus.REUSE for s in statuses[:n_reuse])
    # Reused for at most failure_hold_s (50 ms = 20 ticks, +1 for the tick that starts it).
    assert n_reuse <= ticks_in(wbc.config.failure_hold_s) + 1
    assert all(s is WbcStatus.DAMPING for s in statuses[n_reuse:])
    assert all(o.error and "QP failed" in o.error for o in outs[:n_reuse + 1])
    assert "damping" in outs[n_reuse].error
    assert all(o.error is None for o in outs[n_reuse + 1:])
    for o in outs[n_reuse:]:
        np.testing.assert_array_equal(o.command.kp, 0.0)
        np.testing.assert_array_equal(o.command.tau_ff, 0.0)
        assert (o.command.kd > 0).all()
    return n_reuse


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_zero_torque_limit_is_solved_with_relaxed_contacts(robot):
    """No torque at all cannot hold the robot up: the hard QP is infeasible every tick, and the
    fallback (stance no-acceleration as a cost) commands exactly zero torque; the robot sinks."""
    def derate(wbc: WbcCore, plan: Plan) -> Plan:
        wbc.set_torque_limit_nm(0.0)
        return plan

    height_before = get_robot(robot).base_height_stand_m
    outs, _, wbc, sim, _ = _run_until_failure(robot, derate)
    assert all(o.status is WbcStatus.OK for o in outs)
    assert wbc.qp.relaxed_solves >= len(outs) // 2
    for o in outs:
        np.testing.assert_array_equal(o.command.tau_ff, 0.0)
    assert sim.state.base_pos_world[2] < height_before - 0.02


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_qp_failure_from_an_impossible_plan_reuses_the_last_solution_then_damps(robot):
    def poison(wbc: WbcCore, plan: Plan) -> Plan:
        heights = plan.base_pos_world.copy()
        heights[:, 2] = np.nan  # cannot be tracked; never reaches the solver
        return Plan(**{**{f: getattr(plan, f) for f in plan.field_specs()},
                       "base_pos_world": heights})

    outs, last_good_tau, wbc, sim, good_plan = _run_until_failure(robot, poison)
    n_reuse = _assert_reuse_then_damping(outs, wbc)
    for o in outs[:n_reuse]:
        np.testing.assert_array_equal(o.command.tau_ff, last_good_tau)
    # Damping is latched: a good plan does not leave it, a reset does.
    state = sim.state
    assert wbc.step(state, good_plan).status is WbcStatus.DAMPING
    wbc.reset()
    assert wbc.step(state, good_plan).status is WbcStatus.OK
