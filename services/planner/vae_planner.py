"""The VAE planner (paper §III-B): plan in the learned latent space, every tick.

Each tick: push the measured state into the 400 Hz feature buffer; encode the window X_k (N = 80
states at 200 Hz) to the posterior mean z_k; overwrite z_k[d] with the drive signal of the current
gait parameters (z[d] = offset + sign · A sin³ φ, :mod:`shared.drive_signal`) and, with the
``quadrature`` recipe (ours), the dims in quadrature with it from the same phase
(:mod:`shared.latent_phase`); with the ``paper`` recipe z[d] alone, the encoder infers the rest
from the robot's real state history (§III). Then low-pass the latent
trajectory with a 2nd-order Butterworth at 10 Hz (§IV-C); decode z ⊕ (vx, vy, wz) into the current
and the next 19 states; turn them into the references the WBC tracks:

* the decoded horizon first smoothed by a cubic least-squares fit (:class:`HorizonFit`), so that
  differentiating it does not amplify the decoder's row-to-row error;
* joint angles q from the decoder (the WBC tracks the swing feet through their forward kinematics:
  ``swing_reference = "joints"``), joint rates from the fit;
* the base twist from the decoder, integrated from the measured base pose for position and yaw;
  base height, roll and pitch from the decoded pose relative to the control frame (dc);
* the contact schedule from the performance predictor (3 ticks, then held over the horizon).

The drive signal is the checkpoint's calibrated one (``LatentInfo.drive_calibration``). Until the
buffer holds a full window (0.4 s) the robot stands on a stand plan. The expert is never
consulted in this mode.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from vaeloco.services.planner.recipe import Deviations
from vaeloco.services.planner.stand import StandPlanner, StandPlannerConfig
from vaeloco.shared.cadence_map import load_cadence_map
from vaeloco.shared.clock import CONTROL_RATE_HZ, TICK_S
from vaeloco.shared.drive_signal import DriveSignal
from vaeloco.shared.features import FEATURE_SLICES, FeatureBuffer
from vaeloco.shared.geometry import feet_world, quat_from_roll_pitch_yaw, roll_pitch_yaw
from vaeloco.shared.latent_phase import LatentPhase
from vaeloco.shared.messages import (
    DEFAULT_RECIPE,
    LATENT_RECIPES,
    GaitParams,
    Plan,
    PlannerLatent,
    RobotState,
)
from vaeloco.shared.model_paths import DEFAULT_MODEL
from vaeloco.shared.robots import Robot
from vaeloco.shared.vae_filter import CUTOFF_HZ, LatentLowPass
from vaeloco.shared.vae_model import VaeModel, load_model

MAX_JOINT_LEAD_S = 0.045  # 18 of the decoded horizon's 20 rows (400 Hz)
MAX_TWIST_FEEDBACK_PER_S = 5.0  # the twist feedback's integral gain at most (time constant 0.2 s)
# The twist feedback's correction of the decoder's action at most: vx, vy [m/s], wz [rad/s]
MAX_TWIST_CORRECTION = np.array([0.2, 0.2, 0.3])
MAX_CATCH_UP_TICKS = 40  # ours: 0.1 s of drive phase and latent filter advanced at most per plan


@dataclass(frozen=True)
class VaePlannerConfig:
    model_path: Path = DEFAULT_MODEL
    # 2nd-order Butterworth on the latent trajectory (§IV-C: 10 Hz). Its group delay, 22.5 ms
    # at 10 Hz, is part of the robot's swings' lag behind the drive (BENCHMARKS.md, "The latent
    # filter's delay").
    latent_cutoff_hz: float = CUTOFF_HZ
    contact_threshold: float = 0.5  # predicted probability above which a foot is in stance
    # What the WBC's swing-foot task tracks: "joints" = forward kinematics of the decoded joint
    # angles (§III-B); "feet" = the decoded foot positions (ee) placed with the planned base pose.
    swing_reference: str = "joints"
    # Polynomial degree of the fit that smooths each decoded horizon before differentiating it
    # (ours: see HorizonFit); 3 = cubic over the 20 rows.
    horizon_fit_degree: int = 3
    # Which latent dims the planner writes: "paper" = z[d] alone (§III-B), the encoder infers the
    # trot dims from the state history; "quadrature" (ours) = z[d] and the dims in quadrature
    # with it from the drive's phase (shared.latent_phase), which the shipped models need to
    # leave the dataset's cadence.
    recipe: str = DEFAULT_RECIPE
    # Ours, off by default (the paper: the drive's period is the swing, §III-A): drive at the
    # swing the checkpoint's measured cadence map gives for the commanded one
    # (shared.cadence_map, ``cadence_<recipe>.json`` beside the model).
    cadence_map: bool = False
    # Ours, off by default (the paper tracks the decoded rows as they come): the joint reference
    # (q, qd; what the swing feet track with "joints") taken this far ahead in the decoded
    # horizon, the last row held. The robot's swings lag the drive by 22-50 ms in closed loop
    # (the drive -> plan -> WBC -> foot delay; BENCHMARKS.md, "Where the trot lag's drift comes
    # from"); 0.03 s brings the encoder's trot lag into 90 ± 30° at 0.3125-0.15 s swing, at a
    # cost (a weaker trot, longer full support at stance 0, vx tracked shorter).
    joint_lead_s: float = 0.0
    # Ours, off by default (the paper decodes with the commanded twist as the action): the
    # decoder's action is the command plus the integral of (command - measured base twist)
    # times this gain [1/s], clipped to MAX_TWIST_CORRECTION, held at zero while standing. The
    # decoder plans short of a steady vx command (the time-scaled 6/128: 0.250 m/s for 0.3; the
    # shipped default walks 13.6 % short; BENCHMARKS.md, "Twist feedback"); 1.0 closes the gap
    # with a time constant of about a second.
    twist_feedback_per_s: float = 0.0
    # Ours, off by default (the paper: the contact predictor's schedule as it comes, and at
    # amplitude 0 "the white-space in the contact schedule disappears", §VI): at amplitude 0 the
    # plan has all four feet in stance. The time-scaled 125/256 (20k) with the paper's recipe
    # keeps planning swings there — the encoder's inferred dims still say trot — and steps on
    # until it falls (BENCHMARKS.md, "Standing at amplitude 0").
    stand_at_zero_amplitude: bool = False

    def __post_init__(self) -> None:
        if self.recipe not in LATENT_RECIPES:
            raise ValueError(f"recipe must be one of {LATENT_RECIPES}, not {self.recipe!r}")
        if not 0.0 <= self.joint_lead_s <= MAX_JOINT_LEAD_S:
            raise ValueError(f"joint_lead_s must be in [0, {MAX_JOINT_LEAD_S}] s (inside the "
                             f"decoded horizon), not {self.joint_lead_s}")
        if not 0.0 <= self.twist_feedback_per_s <= MAX_TWIST_FEEDBACK_PER_S:
            raise ValueError(f"twist_feedback_per_s must be in [0, {MAX_TWIST_FEEDBACK_PER_S}]"
                             f" 1/s, not {self.twist_feedback_per_s}")

    @property
    def joint_lead_rows(self) -> int:
        return round(self.joint_lead_s / TICK_S)

    @property
    def deviations(self) -> Deviations:
        """Its departures from the paper's planner (ours), as one value."""
        return Deviations.from_mapping(asdict(self))


class VaePlanner:
    """Plan source ``vae``.

    :meth:`observe` every state of the 400 Hz stream (the encoder window needs each one);
    :meth:`plan` with the newest state whenever a plan is wanted. In lockstep every tick is
    observed and planned; a real-time caller that cannot plan every tick still observes every
    state, and the drive signal and the latent filter advance by the ticks between two plans.
    """

    def __init__(self, config: VaePlannerConfig, robot: Robot,
                 model: VaeModel | None = None) -> None:
        self.config = config
        self.deviation_names = config.deviations.names()  # what planner/latent says of them
        self.robot = robot
        self.model = model or load_model(config.model_path)
        if self.model.latent is None:
            raise ValueError(f"{config.model_path}: checkpoint has no drive dimension")
        self.latent = self.model.latent
        cfg = self.model.config
        self.features = FeatureBuffer(robot.torque_limit_nm, cfg.n_states, cfg.stride,
                                      self.model.anchor)
        self.drive = DriveSignal(CONTROL_RATE_HZ, self.latent.drive_calibration())
        self.cadence = (load_cadence_map(config.model_path, config.recipe)
                        if config.cadence_map else None)
        # Measuring a cadence map (vaeloco.cadence_calibration): drive at this swing [s]
        # whatever the command, also beyond the gait contract's range. None in operation.
        self.drive_swing_override_s: float | None = None
        self.phase = (LatentPhase.from_latent(self.latent) if config.recipe == "quadrature"
                      else None)
        self.filter = LatentLowPass(cfg.latent, config.latent_cutoff_hz, CONTROL_RATE_HZ)
        self.stand = StandPlanner(StandPlannerConfig(), robot)
        self._seq = 0
        self._observed_k = -1  # tick of the newest observed state
        self._planned_k = -1  # tick of the last VAE plan
        self.last_z: np.ndarray | None = None  # filtered latent of the last plan (for logs)
        self.last_z_encoded: np.ndarray | None = None  # the encoder's output, before writing
        self.last_z_written: np.ndarray | None = None  # after writing, before the low-pass
        self.last_drive = 0.0
        self.last_action = np.zeros(3)  # the decoder's action of the last plan (vx, vy, wz)
        self.last_drive_swing_s = 0.0  # the swing the drive ran at in the last plan [s]
        self.twist_correction = np.zeros(3)  # added to the commanded (vx, vy, wz): the feedback
        self._fit: HorizonFit | None = None

    def reset(self) -> None:
        """Forget the history (after a sim reset): stand, from the new pose, until the window
        is full again."""
        self.features.reset()
        self.drive.reset()
        self.filter.reset()
        self.stand.reset()
        self._observed_k = -1
        self._planned_k = -1
        self.last_z = self.last_z_encoded = self.last_z_written = None
        self.last_drive = 0.0
        self.last_action = np.zeros(3)
        self.last_drive_swing_s = 0.0
        self.twist_correction = np.zeros(3)

    @property
    def written_dims(self) -> tuple[int, ...]:
        """The latent dims the planner overwrites (the encoder's value is used for the rest)."""
        phase_dims = self.phase.dims if self.phase is not None else ()
        return (self.latent.drive_dim, *phase_dims)

    def latent_message(self, seq: int) -> PlannerLatent | None:
        """The latent of the last VAE plan (None while standing up), for ``planner/latent``."""
        if self.last_z is None or self._planned_k < 0:
            return None
        return PlannerLatent(k=self._planned_k, seq=seq, drive=float(self.last_drive),
                             z=np.asarray(self.last_z, dtype=float),
                             drive_dim=self.latent.drive_dim,
                             trot_dim=-1 if self.latent.trot_dim is None else self.latent.trot_dim,
                             recipe=self.config.recipe,
                             z_encoded=np.asarray(self.last_z_encoded, dtype=float),
                             action=np.asarray(self.last_action, dtype=float),
                             drive_swing_s=float(self.last_drive_swing_s),
                             deviations=self.deviation_names)

    def observe(self, state: RobotState) -> None:
        """Add a state to the encoder's 400 Hz buffer (a state already seen is ignored)."""
        if state.k > self._observed_k:
            self.features.push(state)
            self._observed_k = state.k

    def drive_swing_s(self, swing_s: float) -> float:
        """The drive's swing [s] for a commanded one: the same, or the cadence map's (or the
        calibration's fixed one)."""
        if self.drive_swing_override_s is not None:
            return self.drive_swing_override_s
        return swing_s if self.cadence is None else self.cadence.drive_swing_s(swing_s)

    def plan(self, state: RobotState, gait: GaitParams) -> Plan:
        """The plan for tick ``state.k`` (observes ``state`` first)."""
        self.observe(state)
        if not self.features.ready:
            return self.stand.plan(state)
        # Ticks since the last plan (1 in lockstep); a gap longer than MAX_CATCH_UP_TICKS (the
        # stream was lost) is not replayed tick by tick in the control loop.
        ticks = 1 if self._planned_k < 0 else min(max(state.k - self._planned_k, 1),
                                                  MAX_CATCH_UP_TICKS)
        self._planned_k = state.k
        mu, _ = self.model.encode_raw(self.features.window())
        swing_s = self.last_drive_swing_s = self.drive_swing_s(gait.swing_s)
        for _ in range(ticks):
            phase_rad = self.drive.phase_unwrapped_rad  # the phase of this tick's drive value
            drive = self.drive.step(swing_s, gait.stance_s, gait.amplitude)
        z = mu.astype(np.float64)
        self.last_z_encoded = z.copy()
        z[self.latent.drive_dim] = self.latent.drive_offset + self.latent.drive_sign * drive
        if self.phase is not None:
            self.phase.write(z, phase_rad, gait.amplitude)
        self.last_z_written = z
        for _ in range(ticks):
            z_filtered = self.filter.step(z)
        self.last_z, self.last_drive = z_filtered, drive
        action = self.last_action = self.action(state, gait, ticks)
        rows = self.model.decode_raw(z_filtered, action)  # (20, 60) feature units
        contacts = self.model.contacts(z_filtered) > self.config.contact_threshold  # (3, 4)
        if self.config.stand_at_zero_amplitude and gait.amplitude == 0.0:
            contacts[:] = True
        return self._plan_from_rows(state, rows, contacts, gait)

    def action(self, state: RobotState, gait: GaitParams, ticks: int = 1) -> np.ndarray:
        """The decoder's action (vx, vy, wz): the commanded twist, plus the twist feedback's
        correction (config) updated with the measured base twist over ``ticks`` ticks."""
        command = np.array([gait.vx, gait.vy, gait.wz])
        gain = self.config.twist_feedback_per_s
        if gain > 0.0:
            if gait.amplitude > 0.0:
                measured = np.asarray(state.base_twist_base)[[0, 1, 5]]
                self.twist_correction = np.clip(
                    self.twist_correction + gain * ticks * TICK_S * (command - measured),
                    -MAX_TWIST_CORRECTION, MAX_TWIST_CORRECTION)
            else:  # standing: nothing to track
                self.twist_correction = np.zeros(3)
        return command + self.twist_correction

    def _plan_from_rows(self, state: RobotState, rows: np.ndarray, contacts: np.ndarray,
                        gait: GaitParams) -> Plan:
        horizon = rows.shape[0]
        dt = TICK_S
        fit = self._horizon_fit(horizon)
        rows = fit.smooth(rows)
        q = rows[:, FEATURE_SLICES["q"]]
        qd = fit.rate(q)
        lead = self.config.joint_lead_rows
        if lead:  # the joint reference ahead (config), the last decoded row held
            q = np.vstack([q[lead:], np.repeat(q[-1:], lead, axis=0)])
            qd = np.vstack([qd[lead:], np.repeat(qd[-1:], lead, axis=0)])
        twist_base = rows[:, FEATURE_SLICES["cdot"]]
        dc = rows[:, FEATURE_SLICES["dc"]]
        # Base pose: yaw and x, y integrated from the measured pose with the decoded twist;
        # height, roll, pitch from the decoded pose relative to the control frame.
        yaw = roll_pitch_yaw(state.base_quat_world)[2] + np.concatenate(
            [[0.0], np.cumsum(twist_base[:-1, 5]) * dt])
        cos_y, sin_y = np.cos(yaw), np.sin(yaw)
        vel_world_xy = np.stack([cos_y * twist_base[:, 0] - sin_y * twist_base[:, 1],
                                 sin_y * twist_base[:, 0] + cos_y * twist_base[:, 1]], axis=1)
        pos_xy = state.base_pos_world[:2] + np.concatenate(
            [np.zeros((1, 2)), np.cumsum(vel_world_xy[:-1], axis=0) * dt])
        height = self.features.anchor_pos_world[2] + dc[:, 2]  # the control frame's origin
        base_pos = np.column_stack([pos_xy, height])
        base_quat = quat_from_roll_pitch_yaw(dc[:, 3], dc[:, 4], yaw)
        # Feet (for logs and plots; the WBC uses the forward kinematics of q).
        feet_base = rows[:, FEATURE_SLICES["ee"]].reshape(horizon, 4, 3)
        foot_pos_world = feet_world(base_pos, base_quat, feet_base).reshape(horizon, 12)
        contact = np.vstack([contacts, np.repeat(contacts[-1:], horizon - contacts.shape[0], 0)])
        self._seq += 1
        return Plan(k=state.k, seq=self._seq, source="vae",
                    swing_reference=self.config.swing_reference,
                    base_pos_world=base_pos, base_quat_world=base_quat,
                    base_twist_base=twist_base, q=q, qd=qd, foot_pos_world=foot_pos_world,
                    foot_vel_world=fit.rate(foot_pos_world),
                    contact=contact.astype(float), gait=gait)

    def _horizon_fit(self, horizon: int) -> HorizonFit:
        if self._fit is None or self._fit.rows != horizon:
            self._fit = HorizonFit(horizon, self.config.horizon_fit_degree, TICK_S)
        return self._fit


class HorizonFit:
    """Least-squares polynomial fit of a decoded horizon, row by row (Savitzky-Golay style).

    The decoder's rows carry an error of ~1 % of each feature's spread that is independent from
    row to row (0.01-0.02 rad between neighbouring rows of q); finite differences at 400 Hz turn
    it into joint rates of several rad/s and accelerations of 10^3 rad/s^2 even for a standing
    robot. Projecting each channel onto polynomials of ``degree`` in time over the 47.5 ms
    horizon keeps the motion (a 0.1-0.6 s swing is smooth at that scale) and gives the rates
    analytically.
    """

    def __init__(self, rows: int, degree: int, dt_s: float) -> None:
        self.rows = rows
        t = np.arange(rows) * dt_s
        degree = min(degree, rows - 1)
        basis = np.vander(t, degree + 1, increasing=True)  # (rows, degree + 1)
        d_basis = np.zeros_like(basis)
        for p in range(1, degree + 1):
            d_basis[:, p] = p * t ** (p - 1)
        pinv = np.linalg.pinv(basis)  # (degree + 1, rows)
        self._smooth = basis @ pinv
        self._rate = d_basis @ pinv

    def smooth(self, values: np.ndarray) -> np.ndarray:
        """The fitted values (rows, ...) of ``values`` (rows, ...)."""
        return np.tensordot(self._smooth, values, axes=1)

    def rate(self, values: np.ndarray) -> np.ndarray:
        """The time derivative [1/s] of the fit of ``values``."""
        return np.tensordot(self._rate, values, axes=1)
