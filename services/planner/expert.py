"""The ``expert`` plan source: a model-based trot planner in the style of Dynamic Gaits (paper
§IV-A), used to make the VAE's training data and as the baseline planner.

Each tick, from the measured state and the gait parameters in effect:

    schedule    ``gait_schedule.TrotSchedule``: the phase of the trot (diagonal pairs alternate,
                full stance between swings), advanced by the ticks elapsed.
    footholds   ``footholds``: each coming step's neutral point (Raibert: the hip at mid-stance
                under the commanded twist, nominal feet under the HFE joints) plus a shift of
                the landing pair chosen by the base planner from the measured CoM state (the
                inverted-pendulum / capture-point correction), within the leg's reach; a
                swinging pair's foothold is frozen late in the swing.
    base        ``base_motion``: the CoM over the rest of this segment and the next four (one gait
                cycle) from the measured CoM state, with the ZMP on the support line in two-foot
                stance and inside the support polygon in full stance; the base follows the CoM
                less the CoM's offset, which the planned leg motion moves; heading from the
                commanded yaw rate; height and attitude level and constant.
    swing feet  ``swing``: lift-off -> foothold, apex at the step height, zero velocity at both
                ends; stance feet stay where they are measured.
    joints      ``leg_ik``: inverse kinematics of the feet for the planned base pose (posture
                reference for the WBC) and joint rates from the feet's velocities.

The base motion is re-solved on a new segment, gait or twist, when the measured CoM leaves the
solved motion, and at least every ``base_replan_ticks``; the ticks between evaluate the last
solution (the footholds it chose are kept) and build the rows on it from the measured state. The
schedule's clock is the state's tick ``k``, so skipped states (real time) neither stretch nor
shorten it.

The commanded twist (vx, vy, wz; base frame) is rate limited before use, so a new command starts
a bounded acceleration the footholds can follow instead of a step; the first gait cycle is
walked in place, which moves the feet from the standing to the walking footprint.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from vaeloco.services.planner.base_motion import (
    BaseMotion,
    BaseMotionConfig,
    BaseMotionPlanner,
    SupportPhase,
)
from vaeloco.services.planner.footholds import (
    FootholdConfig,
    clip_shift,
    neutral_foothold_world,
)
from vaeloco.services.planner.gait_schedule import (
    Phase,
    Segment,
    TrotSchedule,
    is_swing,
    swing_pair,
)
from vaeloco.services.planner.leg_ik import LegKinematics
from vaeloco.services.planner.stand import STAND_SAG_M
from vaeloco.services.planner.swing import swing_foot
from vaeloco.shared.clock import HORIZON_ROWS, TICK_S
from vaeloco.shared.geometry import rotation_2d, rotation_matrix_from_quat_wxyz, wrap_angle, yaw_of
from vaeloco.shared.messages import GaitParams, Plan, RobotState
from vaeloco.shared.robots import LEGS, Robot


@dataclass(frozen=True)
class ExpertPlannerConfig:
    """What the expert planner does (lengths m, times s, angles rad)."""

    swing_s: float = 0.5  # one diagonal pair's swing (paper §IV-A)
    stance_s: float = 0.075  # full stance between swings (paper §IV-A)
    step_height_m: float = 0.10  # swing apex above the ground (paper §IV-A)
    start_stance_s: float = 0.3  # ours: full stance before the first swing
    base_height_m: float | None = None  # None: robot standing height minus STAND_SAG_M
    # Walking footprint: each foot's nominal ("hip") position is under its HFE joint, moved this
    # far outwards along x, at the standing width (ours: keeps B's hip and knee torques in
    # two-foot stance well below its 40 N m at full stride; the standing feet are 0.11 m out).
    footprint_x_offset_m: float = 0.0
    horizon: int = HORIZON_ROWS  # plan rows at 400 Hz (paper §III: current + 19 future states)
    lookahead_segments: int = 4  # base planner: rest of this segment + one gait cycle
    max_accel_mps2: float = 1.0  # rate limit of the commanded linear velocity (ours)
    max_yaw_accel_radps2: float = 2.0  # rate limit of the commanded yaw rate (ours)
    yaw_leash_rad: float = 0.1  # planned heading stays this close to the measured one (ours)
    foothold_freeze_fraction: float = 0.8  # a swinging foot's foothold is fixed after (ours)
    # Base motion re-solve (ours): at a new segment, a new gait or twist, when the measured CoM
    # left the solved trajectory by these errors, and at least every base_replan_ticks; between
    # solves the last solution is evaluated (per-tick work: footholds kept, rows only).
    base_replan_ticks: int = 4
    base_replan_com_error_m: float = 0.01
    base_replan_com_vel_error_mps: float = 0.05
    base_replan_twist_change: float = 0.02  # m/s or rad/s of the rate-limited command
    footholds: FootholdConfig = field(default_factory=FootholdConfig)
    base: BaseMotionConfig = field(default_factory=BaseMotionConfig)

    def __post_init__(self) -> None:
        if self.horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {self.horizon}")
        if not 0.0 < self.foothold_freeze_fraction <= 1.0:
            raise ValueError("foothold_freeze_fraction must be in (0, 1]")
        if self.step_height_m < 0.0:
            raise ValueError(f"step_height_m must be >= 0, got {self.step_height_m}")
        if self.base_replan_ticks < 1:
            raise ValueError(f"base_replan_ticks must be >= 1, got {self.base_replan_ticks}")

    def gait(self, vx: float = 0.0, vy: float = 0.0, wz: float = 0.0) -> GaitParams:
        """The configured trot timing with a twist command (m/s, m/s, rad/s; base frame)."""
        return GaitParams(swing_s=self.swing_s, stance_s=self.stance_s, amplitude=1.0,
                          vx=vx, vy=vy, wz=wz)


@dataclass(frozen=True)
class MeasuredState:
    """What the planner uses of a RobotState, in world frame (xy unless 3D)."""

    base_pos_world: np.ndarray  # (3,)
    yaw_rad: float
    feet_world: np.ndarray  # (4, 3) foot sphere centres
    com_world: np.ndarray  # (3,)
    com_vel_world: np.ndarray  # (3,)
    base_vel_world: np.ndarray  # (3,)


@dataclass(frozen=True)
class _BaseSolve:
    """A base-motion solution and what it was solved for."""

    base: BaseMotion
    k: int  # tick of the state it started from
    segment: int
    gait: GaitParams
    twist_cmd: np.ndarray  # (3,) rate-limited command then


class ExpertPlanner:
    """Plan source ``expert``: call :meth:`plan` once per tick with the latest state and gait.

    The gait's ``swing_s`` / ``stance_s`` set the timing and ``vx``, ``vy``, ``wz`` the twist;
    ``amplitude`` (the VAE's drive-signal amplitude) is not used: the step height is
    ``config.step_height_m``.
    """

    def __init__(self, config: ExpertPlannerConfig, robot: Robot) -> None:
        self.config = config
        self.robot = robot
        self.model = robot.pin_model
        self.data = self.model.createData()
        self.legs = LegKinematics(robot)
        self.base_planner = BaseMotionPlanner(config.base)
        self.base_height_m = (robot.base_height_stand_m - STAND_SAG_M
                              if config.base_height_m is None else config.base_height_m)
        q_pin = robot.pin_configuration(np.zeros(3), np.array([1.0, 0, 0, 0]), robot.q_stand)
        com_offset_stand = pin.centerOfMass(self.model, self.data, q_pin)
        self.com_height_m = float(self.base_height_m + com_offset_stand[2])
        self.hip_xy_base = self._footprint(robot, q_pin)  # nominal foot positions, base frame
        self.ground_foot_z_m = robot.foot_radius_m  # sphere centre height on the ground
        self._seq = 0
        self.base_solves = 0  # how often the base motion was solved (the rest: evaluated)
        self.reset()

    # ------------------------------------------------------------------------------ API
    def reset(self) -> None:
        """Forget the walk (e.g. after a sim reset): the next state starts it anew, standing."""
        self.schedule = TrotSchedule(self.config.start_stance_s)
        self._k: int | None = None
        self._gait = self.config.gait()
        self._twist_cmd = np.zeros(3)  # rate-limited (vx, vy, wz) in use
        self._yaw_ref = 0.0
        self._contact = np.ones(4)
        self._liftoff_world = np.zeros((4, 3))
        self._target_world = np.zeros((4, 3))
        self._q_rows: np.ndarray | None = None
        self._swings_done = 0
        self.last_base_motion: BaseMotion | None = None
        self._base_solve: _BaseSolve | None = None
        self.last_phase: Phase = self.schedule.phase

    @property
    def contact_now(self) -> np.ndarray:
        """(4,) planned contact of the tick of the last plan (1 stance, 0 swing)."""
        return self._contact.copy()

    def plan(self, state: RobotState, gait: GaitParams | None = None) -> Plan:
        """The plan for ticks state.k .. state.k + horizon - 1."""
        gait = gait or self.config.gait()
        measured = self._measure(state)
        if self._k is None:
            self._start(state, measured)
            elapsed_s = 0.0
        else:
            elapsed_s = max(state.k - self._k, 0) * TICK_S
            self.schedule.advance(elapsed_s, self._gait)
        self._k = state.k
        self._gait = gait
        phase = self.schedule.phase
        if phase.segment != self.last_phase.segment and is_swing(self.last_phase.segment):
            self._swings_done += 1
        self._filter_command(gait, elapsed_s, measured.yaw_rad)

        self.last_phase = phase
        contact = phase.contact
        lifted = (self._contact > 0.5) & (contact < 0.5)
        self._liftoff_world[lifted] = measured.feet_world[lifted]
        self._contact = contact.copy()

        base, age_s = self._base_motion(state.k, measured, phase, gait)
        self.last_base_motion = base
        plan = self._rows(state, measured, base, gait, age_s)
        self._seq += 1
        return plan

    # ------------------------------------------------------------------------------ internals
    def _footprint(self, robot: Robot, q_pin: np.ndarray) -> np.ndarray:
        """(4, 2) nominal foot xy in the base frame: under the HFE joints, standing width."""
        data = self.model.createData()
        pin.framesForwardKinematics(self.model, data, q_pin)
        feet = np.array([data.oMf[f].translation for f in robot.foot_frame_ids])
        hfe_x = np.array([data.oMi[self.model.getJointId(f"{leg}_HFE")].translation[0]
                          for leg in LEGS])
        x = hfe_x + np.sign(hfe_x) * self.config.footprint_x_offset_m
        return np.column_stack([x, feet[:, 1]])

    def _measure(self, state: RobotState) -> MeasuredState:
        rot = rotation_matrix_from_quat_wxyz(state.base_quat_world)
        base = np.asarray(state.base_pos_world, dtype=float)
        feet = base + state.foot_pos_base.reshape(4, 3) @ rot.T
        q_pin = self.robot.pin_configuration(base, state.base_quat_world, state.q)
        v_pin = self.robot.pin_velocity(state.base_twist_base, state.qd)
        com = pin.centerOfMass(self.model, self.data, q_pin, v_pin)
        return MeasuredState(base_pos_world=base, yaw_rad=yaw_of(rot), feet_world=feet,
                             com_world=np.array(com), com_vel_world=np.array(self.data.vcom[0]),
                             base_vel_world=rot @ state.base_twist_base[0:3])

    def _start(self, state: RobotState, measured: MeasuredState) -> None:
        self._yaw_ref = measured.yaw_rad
        self._liftoff_world = measured.feet_world.copy()
        self._target_world = measured.feet_world.copy()
        self._target_world[:, 2] = self.ground_foot_z_m
        self._q_rows = np.tile(np.asarray(state.q, dtype=float), (self.config.horizon, 1))

    def _filter_command(self, gait: GaitParams, elapsed_s: float, yaw_measured: float) -> None:
        """Rate-limit the twist command and advance the planned heading."""
        cfg = self.config
        command = np.array([gait.vx, gait.vy, gait.wz])
        if self._swings_done < 2:
            command[:] = 0.0  # first cycle in place: the feet move to the walking footprint
        step = command - self._twist_cmd
        limit = elapsed_s * np.array([cfg.max_accel_mps2, cfg.max_accel_mps2,
                                      cfg.max_yaw_accel_radps2])
        self._twist_cmd += np.clip(step, -limit, limit)
        self._yaw_ref += self._twist_cmd[2] * elapsed_s
        lead = wrap_angle(self._yaw_ref - yaw_measured)
        leash = self.config.yaw_leash_rad
        self._yaw_ref = yaw_measured + min(max(lead, -leash), leash)

    def _touchdown_in_s(self, leg: int, timeline: list[Segment]) -> float | None:
        """Time to the end of the leg's current or next swing in the timeline."""
        for seg in timeline:
            if is_swing(seg.segment) and leg in swing_pair(seg.segment):
                return seg.end_s
        return None

    def _frozen(self, leg: int, phase: Phase) -> bool:
        """A swinging foot's foothold is fixed late in the swing."""
        return (phase.contact[leg] < 0.5
                and phase.fraction > self.config.foothold_freeze_fraction)

    def _neutral_footholds(self, measured: MeasuredState, timeline: list[Segment],
                           phase: Phase, gait: GaitParams) -> np.ndarray:
        """(4, 3) neutral footholds of each foot's coming touch-down (frozen ones kept)."""
        half_stance_s = 0.5 * (gait.swing_s + 2.0 * gait.stance_s)
        v_cmd, wz = self._twist_cmd[0:2], self._twist_cmd[2]
        out = self._target_world.copy()
        for leg in range(4):
            touchdown_s = self._touchdown_in_s(leg, timeline)
            if touchdown_s is None or self._frozen(leg, phase):
                continue
            xy = neutral_foothold_world(measured.base_pos_world[0:2], self._yaw_ref, v_cmd, wz,
                                        self.hip_xy_base[leg], touchdown_s + half_stance_s)
            out[leg] = (xy[0], xy[1], self.ground_foot_z_m)
        return out

    def _base_motion(self, k: int, measured: MeasuredState, phase: Phase,
                     gait: GaitParams) -> tuple[BaseMotion, float]:
        """The base motion in use and its age [s]: the last solution while it still holds (same
        segment, gait and twist, the measured CoM on it, younger than ``base_replan_ticks``),
        else a new one from the measured state (which also moves the coming footholds)."""
        cfg = self.config
        last = self._base_solve
        if last is not None:
            age_ticks = k - last.k
            if (0 <= age_ticks < cfg.base_replan_ticks and phase.segment == last.segment
                    and (gait.swing_s, gait.stance_s) == (last.gait.swing_s, last.gait.stance_s)
                    and np.abs(self._twist_cmd - last.twist_cmd).max()
                    <= cfg.base_replan_twist_change):
                age_s = age_ticks * TICK_S
                com, com_vel, _ = last.base.com_at(np.array([age_s]))
                if (np.abs(com[0] - measured.com_world[0:2]).max() <= cfg.base_replan_com_error_m
                        and np.abs(com_vel[0] - measured.com_vel_world[0:2]).max()
                        <= cfg.base_replan_com_vel_error_mps):
                    return last.base, age_s
        timeline = self.schedule.timeline(gait, cfg.lookahead_segments)
        base = self._plan_base(measured, timeline, phase, gait)
        self._base_solve = _BaseSolve(base, k, phase.segment, gait, self._twist_cmd.copy())
        self.base_solves += 1
        return base, 0.0

    def _plan_base(self, measured: MeasuredState, timeline: list[Segment], phase: Phase,
                   gait: GaitParams) -> BaseMotion:
        """The CoM motion over the timeline; sets the footholds of the pairs still to land."""
        neutral = self._neutral_footholds(measured, timeline, phase, gait)
        feet = measured.feet_world.copy()
        shift_of_pair: dict[tuple[int, int], int] = {}  # pairs whose landing the planner moves
        phases, v_ref = [], []
        v_cmd_base, wz = self._twist_cmd[0:2], self._twist_cmd[2]
        landed: tuple[int, int] | None = None  # the pair that landed last in the timeline
        for seg in timeline:
            stance = seg.contact > 0.5
            shift = None
            if stance.sum() == 2 and landed is not None and not self._frozen(landed[0], phase):
                shift = shift_of_pair.setdefault(landed, len(shift_of_pair))
            phases.append(SupportPhase(seg.duration_s, feet[stance, 0:2], shift))
            yaw_mid = self._yaw_ref + wz * (seg.start_s + 0.5 * seg.duration_s)
            v_ref.append(rotation_2d(yaw_mid) @ v_cmd_base)
            if is_swing(seg.segment):
                landed = swing_pair(seg.segment)
                feet[list(landed)] = neutral[list(landed)]
        base = self.base_planner.plan(measured.com_world[0:2], measured.com_vel_world[0:2],
                                      phases, np.array(v_ref), self.com_height_m,
                                      self._yaw_ref, self.config.footholds.max_shift_m)
        self._target_world = neutral
        for pair, index in shift_of_pair.items():
            offset = clip_shift(base.shifts_xy[index], self._yaw_ref, self.config.footholds)
            for leg in pair:
                self._target_world[leg, 0:2] += offset
        return base

    def _feet_rows(self, measured: MeasuredState, phases: list[Phase],
                   gait: GaitParams) -> tuple[np.ndarray, np.ndarray]:
        """Planned feet positions and velocities (H, 4, 3) over the horizon."""
        horizon = len(phases)
        contact = np.array([ph.contact for ph in phases])
        pos = np.repeat(measured.feet_world[None], horizon, axis=0)
        vel = np.zeros((horizon, 4, 3))
        for leg in range(4):
            swing_rows = np.flatnonzero(contact[:, leg] < 0.5)
            if swing_rows.size == 0:
                continue
            # A foot swinging now starts from its lift-off point, one lifting later from here.
            start = (self._liftoff_world[leg] if contact[0, leg] < 0.5
                     else measured.feet_world[leg])
            fractions = np.array([phases[i].fraction for i in swing_rows])
            p, v = swing_foot(start, self._target_world[leg], fractions,
                              self.config.step_height_m, 1.0 / gait.swing_s)
            pos[swing_rows, leg] = p
            vel[swing_rows, leg] = v
            pos[swing_rows[-1] + 1:, leg] = self._target_world[leg]  # landed (one swing at most)
        return pos, vel

    def _com_offset_change(self, q: np.ndarray, yaw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """How far (H, 2) [m] and how fast (H, 2) [m/s] the planned leg motion (joint rows q)
        moves the CoM relative to the base (world xy) from row 0: the CoM Jacobian of the joints
        in the base frame, at row 0, times the joint change."""
        q_pin = self.robot.pin_configuration(np.zeros(3), np.array([1.0, 0, 0, 0]), q[0])
        jac_com = pin.jacobianCenterOfMass(self.model, self.data, q_pin)[0:2, self.robot.pin_v_idx]
        change_base = (q - q[0]) @ jac_com.T  # (H, 2) base frame
        c, s = np.cos(yaw), np.sin(yaw)
        change = np.column_stack([c * change_base[:, 0] - s * change_base[:, 1],
                                  s * change_base[:, 0] + c * change_base[:, 1]])
        rate = np.gradient(change, TICK_S, axis=0)
        return change, rate

    def _rows(self, state: RobotState, measured: MeasuredState, base: BaseMotion,
              gait: GaitParams, base_age_s: float = 0.0) -> Plan:
        """The plan's rows: base from the CoM motion (solved ``base_age_s`` ago), feet, joints by
        inverse kinematics."""
        horizon = self.config.horizon
        t = np.arange(horizon) * TICK_S
        com, com_vel, _ = base.com_at(t + base_age_s)
        wz = self._twist_cmd[2]
        yaw = self._yaw_ref + wz * t
        quat = np.column_stack([np.cos(yaw / 2), np.zeros(horizon), np.zeros(horizon),
                                np.sin(yaw / 2)])
        c, s = np.cos(yaw), np.sin(yaw)
        rot = np.zeros((horizon, 3, 3))
        rot[:, 0, 0], rot[:, 0, 1], rot[:, 1, 0], rot[:, 1, 1] = c, -s, s, c
        rot[:, 2, 2] = 1.0
        phases = self.schedule.preview(horizon, TICK_S, gait)
        feet, feet_vel = self._feet_rows(measured, phases, gait)

        # Base = CoM - (CoM relative to the base): measured now, then moved by the planned legs
        # (their motion taken from the last plan's joint rows, close enough for this).
        offset = measured.com_world[0:2] - measured.base_pos_world[0:2]
        offset_rate = measured.com_vel_world[0:2] - measured.base_vel_world[0:2]
        q_guess = self._joint_guess(state.q)
        change, change_rate = self._com_offset_change(q_guess, yaw)
        base_pos = np.column_stack([com - offset - change, np.full(horizon, self.base_height_m)])
        base_vel = np.column_stack([com_vel - offset_rate - (change_rate - change_rate[0]),
                                    np.zeros(horizon)])
        rel = feet - base_pos[:, None, :]
        q, jac = self._inverse_kinematics(self._feet_in_base(feet, base_pos, rot), q_guess)
        rel_vel_world = feet_vel - base_vel[:, None, :]  # minus omega x rel, omega = (0, 0, wz)
        rel_vel_world[:, :, 0] += wz * rel[:, :, 1]
        rel_vel_world[:, :, 1] -= wz * rel[:, :, 0]
        qd = self.legs.joint_rates(jac, np.einsum("hji,hlj->hli", rot, rel_vel_world))
        self._q_rows = np.vstack([q[1:], q[-1:]])

        lin_base = np.einsum("hji,hj->hi", rot, base_vel)
        twist = np.column_stack([lin_base, np.zeros((horizon, 2)), np.full(horizon, wz)])
        contact = np.array([ph.contact for ph in phases])
        return Plan(
            k=state.k, seq=self._seq, source="expert", swing_reference="feet",
            base_pos_world=base_pos, base_quat_world=quat, base_twist_base=twist,
            q=q, qd=qd, foot_pos_world=feet.reshape(horizon, 12),
            foot_vel_world=feet_vel.reshape(horizon, 12), contact=contact, gait=gait)

    def _joint_guess(self, q_measured: np.ndarray) -> np.ndarray:
        """The last plan's joint rows shifted by a tick, or the measured joints if they drifted
        away (first tick, a flipped or disturbed leg)."""
        guess = self._q_rows
        if guess is None or np.abs(guess[0] - q_measured).max() > 0.3:
            guess = np.tile(np.asarray(q_measured, dtype=float), (self.config.horizon, 1))
        return guess

    def _inverse_kinematics(self, feet_base: np.ndarray,
                            guess: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joint angles of the rows and the feet Jacobians there; re-solved from the standing
        pose if a knee ended up bent the wrong way (the branch of ``q_stand``)."""
        # Warm-started rows are within a millimetre: one Newton step leaves ~1 um.
        q, jac, _ = self.legs.inverse(feet_base, guess, quadratic_m=1e-3)
        knee_sign = np.sign(self.robot.q_stand[2::3])
        if (q[:, 2::3] * knee_sign <= 0.0).any():
            q, jac, _ = self.legs.inverse(feet_base, np.tile(self.robot.q_stand, (len(q), 1)))
        return q, jac

    @staticmethod
    def _feet_in_base(feet_world: np.ndarray, base_pos_world: np.ndarray,
                      rot_world_base: np.ndarray) -> np.ndarray:
        """(H, 4, 3) feet in the (planned) base frame."""
        return np.einsum("hji,hlj->hli", rot_world_base, feet_world - base_pos_world[:, None, :])
