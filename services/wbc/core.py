"""WBC core: RobotState + Plan -> JointCommand, one QP per 400 Hz tick. No I/O.

The Zenoh adapter calls :meth:`WbcCore.step` with the latest state, the latest plan and the robot
time at which that plan arrived; it publishes ``output.command`` on ``wbc/command`` and, when
``output.error`` is set, an Error on ``wbc/error``. A stale *state* stream is the adapter's to
detect; it can send :meth:`WbcCore.damping_command` meanwhile.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from vaeloco.services.wbc.config import WbcConfig
from vaeloco.services.wbc.contact_gate import TouchdownGate
from vaeloco.services.wbc.hold import hold_plan
from vaeloco.services.wbc.model import PlanKinematics, WholeBodyModel
from vaeloco.services.wbc.qp import QpResult, TaskTargets, WholeBodyQp
from vaeloco.services.wbc.qp_blocks import NJ
from vaeloco.services.wbc.reference import TickReference, sample_plan
from vaeloco.services.wbc.safety import FailureSupervisor, WbcStatus, plan_is_fresh
from vaeloco.services.wbc.tasks import (
    base_acceleration_des,
    posture_acceleration_des,
    swing_foot_acceleration_des,
)
from vaeloco.shared.messages import JointCommand, Plan, RobotState
from vaeloco.shared.robots import GRAVITY_WORLD_MPS2, NUM_LEGS, get_robot


@dataclass(frozen=True)
class WbcSolution:
    """The QP solution a command was made from (for tests, logs and benchmarks)."""

    k: int  # tick it was solved for
    qdd: np.ndarray  # (18,) generalised acceleration, pinocchio convention
    qdd_joints: np.ndarray  # (12,) rad/s^2, canonical order
    tau_nm: np.ndarray  # (12,) joint torques, canonical order
    forces_world: np.ndarray  # (4, 3) N, ground reaction on each foot (0 for swing feet)
    stance: np.ndarray  # (4,) bool, feet treated as stance
    iterations: int


@dataclass(frozen=True)
class WbcOutput:
    """What one tick produced."""

    command: JointCommand
    status: WbcStatus  # ok | hold | reuse | damping (a str)
    error: str | None  # set on each failed solve and on every change into hold / damping
    solve_time_s: float  # wall time of model update + QP build + solve (s)
    solution: WbcSolution | None  # this tick's solution; None unless the QP succeeded
    solver_time_s: float = 0.0  # of which proxsuite itself (update + solve) (s)


class WbcCore:
    """Whole-body controller for one robot."""

    def __init__(self, config: WbcConfig | None = None) -> None:
        self.config = config or WbcConfig()
        self.robot = get_robot(self.config.robot)
        limit = self.config.torque_limit_nm
        self.torque_limit_nm = self.robot.torque_limit_nm if limit is None else limit
        self.model = WholeBodyModel(self.robot)
        self.plan_kinematics = PlanKinematics(self.robot)
        self.qp = WholeBodyQp(self.config, self.torque_limit_nm)
        self.supervisor = FailureSupervisor(self.config.failure_hold_s)
        self._joint_of_pin = self.robot.pin_v_idx - 6  # canonical joint j -> pinocchio joint
        self._weight_n = -self.robot.mass_kg * GRAVITY_WORLD_MPS2[2]
        self._seq = 0
        self._hold: Plan | None = None
        self._last_good: WbcSolution | None = None
        self._last_forces_world = np.zeros((NUM_LEGS, 3))
        air_s = self.config.touchdown_min_air_s
        self.touchdown = (None if air_s is None else
                          TouchdownGate(max(1, round(air_s * self.config.control_rate_hz)),
                                        self.config.late_touchdown_height_m))

    # ------------------------------------------------------------------------------ control
    def step(self, state: RobotState, plan: Plan | None,
             plan_received_t_s: float | None = None) -> WbcOutput:
        """Command for tick ``state.k``.

        Args:
            state: the measured state of this tick.
            plan: the latest plan (None: none received yet).
            plan_received_t_s: robot time (``RobotState.t``) at which ``plan`` arrived; None means
                "just now" (lockstep, in-process use).
        """
        if self.supervisor.damping_latched:
            return WbcOutput(self.damping_command(state.k), WbcStatus.DAMPING, None, 0.0, None)
        start = time.perf_counter()
        error = None
        if plan is not None and plan_is_fresh(state.t, plan_received_t_s,
                                              self.config.plan_timeout_s):
            self._hold = None
            active, status = plan, WbcStatus.OK
        else:
            if self._hold is None:
                self._hold = hold_plan(state)
                error = ("no plan received: holding the stance" if plan is None else
                         f"plan stale ({1e3 * (state.t - plan_received_t_s):.1f} ms > "
                         f"{1e3 * self.config.plan_timeout_s:.0f} ms): holding the stance")
            active, status = self._hold, WbcStatus.HOLD

        result, ref = self._solve(state, active)
        solve_time_s = time.perf_counter() - start
        if result.ok:
            self.supervisor.on_success()
            solution = self._solution(state.k, result, ref.stance)
            self._last_good = solution
            self._last_forces_world = solution.forces_world
            return WbcOutput(self._command(state, solution), status, error, solve_time_s,
                             solution, result.solver_time_s)

        verdict = self.supervisor.on_failure(state.t, self._last_good is not None)
        if verdict is WbcStatus.REUSE:
            reason = (f"QP failed at tick {state.k} ({result.status}): reusing the solution of "
                      f"tick {self._last_good.k}")
            return WbcOutput(self._command(state, self._last_good), WbcStatus.REUSE, reason,
                             solve_time_s, None, result.solver_time_s)
        why = ("with no good solution to reuse" if self._last_good is None else
               f"for longer than {1e3 * self.config.failure_hold_s:.0f} ms")
        reason = (f"QP failed at tick {state.k} ({result.status}) {why}: damping "
                  f"(latched until reset)")
        return WbcOutput(self.damping_command(state.k), WbcStatus.DAMPING, reason, solve_time_s,
                         None, result.solver_time_s)

    def damping_command(self, k: int) -> JointCommand:
        """Safe damping: kp = 0, kd = ``drives.damping_kd``, tau_ff = 0 (no NaN, whatever came)."""
        zeros = np.zeros(NJ)
        return JointCommand(k=k, seq=self._next_seq(), tau_ff=zeros, q_ref=zeros, qd_ref=zeros,
                            kp=zeros, kd=np.full(NJ, self.config.drives.damping_kd))

    def reset(self) -> None:
        """Forget history and leave a latched damping (e.g. after the sim was reset)."""
        self.supervisor.reset()
        self._hold = None
        self._last_good = None
        self._last_forces_world = np.zeros((NUM_LEGS, 3))
        if self.touchdown is not None:
            self.touchdown.reset()

    def set_torque_limit_nm(self, limit_nm: float) -> None:
        """Derate (or restore) the joint torque limit used by the QP [N*m]."""
        if not limit_nm >= 0.0:
            raise ValueError(f"torque limit must be >= 0, got {limit_nm}")
        self.torque_limit_nm = float(limit_nm)
        self.qp.torque_limit_nm = float(limit_nm)

    # ------------------------------------------------------------------------------ internals
    def _solve(self, state: RobotState, plan: Plan) -> tuple[QpResult, TickReference]:
        cfg = self.config
        model = self.model
        model.update(state.base_pos_world, state.base_quat_world, state.base_twist_base,
                     state.q, state.qd)
        ref = sample_plan(plan, state.k, cfg.control_rate_hz, self.plan_kinematics)
        if self.touchdown is not None:
            ref = self._gate_touchdowns(ref, state.contact)
        stance = ref.stance
        swing_acc = {int(leg): swing_foot_acceleration_des(model, ref, int(leg), cfg.gains)
                     for leg in np.flatnonzero(~stance)}
        posture_pin = np.empty(NJ)
        posture_pin[self._joint_of_pin] = posture_acceleration_des(state.q, state.qd, ref,
                                                                   cfg.gains)
        targets = TaskTargets(
            base_acc=base_acceleration_des(model, ref, cfg.gains),
            swing_acc=swing_acc,
            posture_acc=posture_pin,
            force_ref_world=self._force_reference(stance),
            max_normal_force_n=self._max_normal_force(ref))
        return self.qp.solve(model, stance, targets), ref

    def _gate_touchdowns(self, ref: TickReference, contact: np.ndarray) -> TickReference:
        """The stance set after the touchdown gate; a late foot reaches down to the ground."""
        feet_z = self.model.foot_pos_world[:, 2]
        touching = contact > 0.5
        ground_z = feet_z[touching].mean() if touching.any() else feet_z.min()
        stance = self.touchdown.update(ref.stance, contact, feet_z - ground_z)
        late = self.touchdown.late
        if not late.any():
            return dataclasses.replace(ref, stance=stance)
        foot_pos, foot_vel = ref.foot_pos_world.copy(), ref.foot_vel_world.copy()
        foot_acc = ref.foot_acc_world.copy()
        foot_pos[late, 2] = ground_z
        foot_vel[late, 2] = -self.config.late_touchdown_speed_mps
        foot_acc[late, 2] = 0.0
        return dataclasses.replace(ref, stance=stance, foot_pos_world=foot_pos,
                                   foot_vel_world=foot_vel, foot_acc_world=foot_acc)

    def _force_reference(self, stance: np.ndarray) -> np.ndarray:
        """Equal share of the weight on each stance foot, vertical (regularisation target)."""
        nc = int(stance.sum())
        ref = np.zeros((nc, 3))
        if nc:
            ref[:, 2] = self._weight_n / nc
        return ref.reshape(3 * nc)

    def _max_normal_force(self, ref: TickReference) -> np.ndarray:
        """Upper bound of f_z per stance foot; a foot about to lift off is unloaded linearly.

        With n ticks to its planned lift-off (n <= unload_ticks), the bound is the foot's last
        normal force times (n - 1) / n, so the load falls linearly to the minimum at lift-off.
        """
        cfg = self.config
        out = []
        for leg in np.flatnonzero(ref.stance):
            n = int(ref.ticks_to_liftoff[leg])
            bound = cfg.max_normal_force_n
            if n <= cfg.unload_ticks:
                last = self._last_forces_world[leg, 2]
                if last > 0.0:
                    bound = min(bound, last * (n - 1) / n)
            out.append(max(bound, cfg.min_normal_force_n))
        return np.array(out)

    def _solution(self, k: int, result: QpResult, stance: np.ndarray) -> WbcSolution:
        v_idx = self.robot.pin_v_idx
        return WbcSolution(k=k, qdd=result.qdd, qdd_joints=result.qdd[v_idx],
                           tau_nm=result.tau_pin_nm[self._joint_of_pin],
                           forces_world=result.forces_world, stance=stance.copy(),
                           iterations=result.iterations)

    def _command(self, state: RobotState, solution: WbcSolution) -> JointCommand:
        """Feed-forward torques and the joint PD reference: the tick-average of the planned motion.

        The drive holds ``q_ref`` / ``qd_ref`` constant over the whole tick (the sim applies them
        at every physics substep), while the solved motion is q(t) = q + qd t + qdd t^2 / 2 from
        the measured state at the tick's start. Its average over the tick, q + qd dt / 2 +
        qdd dt^2 / 6 (rate qd + qdd dt / 2), is the reference the PD should hold: the end-of-tick
        state held over the tick leads the joint by about qd dt / 2 on average, so the PD adds
        kp dt / 2 * qd, a negative damping that runs light swing legs ahead of the plan.
        """
        dt = self.config.dt_s
        drives = self.config.drives
        qdd = solution.qdd_joints
        stance_joints = np.repeat(solution.stance, 3)
        limit = self.torque_limit_nm
        return JointCommand(
            k=state.k, seq=self._next_seq(),
            tau_ff=np.clip(solution.tau_nm, -limit, limit),
            q_ref=state.q + 0.5 * state.qd * dt + qdd * dt * dt / 6.0,
            qd_ref=state.qd + 0.5 * qdd * dt,
            kp=np.where(stance_joints, drives.stance_kp, drives.swing_kp),
            kd=np.where(stance_joints, drives.stance_kd, drives.swing_kd))

    def _next_seq(self) -> int:
        seq = self._seq
        self._seq += 1
        return seq
