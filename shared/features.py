"""The VAE's state vector x_k (paper §III, eq. 1): one implementation, training and run time.

x_k (60 values, in this order; legs LF, RF, LH, RH; joints HAA, HFE, KFE):

    q        0:12   joint angles [rad]
    ee      12:24   foot positions in the base frame [m] (``foot_pos_base``)
    tau     24:36   applied joint torques / the robot's torque limit [-] (§IV-C: lets ANYmal C
                    reuse an ANYmal B model)
    lambda  36:48   ground reaction force on each foot [N] in the *heading frame* (world rotated
                    by the base yaw: z is the ground normal, x/y are forward/left of the robot),
                    zeroed when the foot measures no contact (§IV-C)
    cdot    48:54   base twist in the base frame: linear [m/s] then angular [rad/s]
    dc      54:60   base pose relative to the control frame (ours, see below): position of the
                    base in the anchor's heading frame [m] (x, y, z), then roll, pitch [rad] of
                    the base (ZYX Euler angles) and yaw relative to the anchor's yaw [rad],
                    wrapped to (-pi, pi]

Control frame (ours): a pose (base position, base yaw) latched from the state stream. It is
re-anchored (i) at the first state of the stream; (ii) once per gait cycle, at the touchdown of
the diagonal pair LF+RH: the first tick at which both LF and RH measure contact after a tick at
which they did not both, provided at least ``min_interval_ticks`` passed since the last anchor
(debounces touchdown chatter); (iii) whenever ``max_interval_ticks`` passed without an anchor
(standing still). The anchor tick's own row is expressed in the new anchor (dc position = 0).

Encoder window (eq. 1): X_k = [x_{k-r(N-1)}, ..., x_{k-r}, x_k], N = 80 rows spaced r = 2 ticks
(f_enc = 200 Hz) out of the 400 Hz stream; it needs the last r(N-1)+1 = 159 rows.
:class:`FeatureBuffer` builds it one RobotState at a time; :func:`episode_features` and
:func:`encoder_windows` build the same windows from episode arrays, vectorised.

Standardisation (:class:`FeatureStats`) uses the training set's per-feature mean and std, stored
in the checkpoint.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from vaeloco.shared.geometry import roll_pitch_yaw, wrap_angle
from vaeloco.shared.robots import CANONICAL_JOINT_NAMES, LEGS, ROBOT_SPECS

N_STATES = 80  # N (§IV-B)
STRIDE_TICKS = 2  # r = f_c / f_enc, f_enc = 200 Hz (§IV-B)
CONTACT_TICKS = 3  # current + J - 1 = 2 future contact predictions (§IV-B)

FEATURE_SLICES: dict[str, slice] = {
    "q": slice(0, 12),
    "ee": slice(12, 24),
    "tau": slice(24, 36),
    "lambda": slice(36, 48),
    "cdot": slice(48, 54),
    "dc": slice(54, 60),
}
STATE_DIM = 60

_XYZ = ("x", "y", "z")
FEATURE_NAMES: tuple[str, ...] = (
    tuple(f"q_{j}_rad" for j in CANONICAL_JOINT_NAMES)
    + tuple(f"ee_{leg}_{a}_base_m" for leg in LEGS for a in _XYZ)
    + tuple(f"tau_{j}_rel" for j in CANONICAL_JOINT_NAMES)
    + tuple(f"lambda_{leg}_{a}_heading_n" for leg in LEGS for a in _XYZ)
    + tuple(f"v_{a}_base_mps" for a in _XYZ)
    + tuple(f"w_{a}_base_radps" for a in _XYZ)
    + ("dc_x_anchor_m", "dc_y_anchor_m", "dc_z_anchor_m", "dc_roll_rad", "dc_pitch_rad",
       "dc_yaw_rel_rad")
)
assert len(FEATURE_NAMES) == STATE_DIM

# What a state row needs from a RobotState / an episode.
STATE_FIELDS = ("q", "foot_pos_base", "tau", "foot_force_world", "contact", "base_twist_base",
                "base_pos_world", "base_quat_world")

PAIR_A_LEGS = (0, 3)  # LF, RH: their joint touchdown re-anchors the control frame


def torque_limit_nm(robot: str) -> float:
    """The torque limit [N*m] the features divide torques by (40 ANYmal B, 80 ANYmal C)."""
    return float(ROBOT_SPECS[robot].torque_limit_nm)


@dataclass(frozen=True)
class AnchorConfig:
    """When the control frame of dc is re-anchored (see module docstring)."""

    min_interval_ticks: int = 40  # 0.1 s: debounce of the LF+RH touchdown
    max_interval_ticks: int = 1000  # 2.5 s: re-anchor anyway (standing still)


class AnchorTracker:
    """Decides, tick by tick, whether the control frame is re-anchored (one rule for both paths)."""

    def __init__(self, config: AnchorConfig | None = None) -> None:
        self.config = config or AnchorConfig()
        self._ticks_since = -1  # -1: no anchor yet
        self._prev_both = True

    def update(self, contact: np.ndarray) -> bool:
        """Feed one tick's measured contact (4,); True if this tick re-anchors."""
        both = bool(contact[PAIR_A_LEGS[0]] > 0.5 and contact[PAIR_A_LEGS[1]] > 0.5)
        touchdown = both and not self._prev_both
        self._prev_both = both
        if self._ticks_since < 0:
            anchored = True
        else:
            since = self._ticks_since + 1
            anchored = (touchdown and since >= self.config.min_interval_ticks) or (
                since >= self.config.max_interval_ticks)
        self._ticks_since = 0 if anchored else self._ticks_since + 1
        return anchored


def state_rows(arrays: Mapping[str, np.ndarray], anchor_pos_world: np.ndarray,
               anchor_yaw_rad: np.ndarray, torque_limit: float,
               out: np.ndarray | None = None) -> np.ndarray:
    """Feature rows (T, 60) from (T, ...) state arrays and each row's anchor (T, 3), (T,).

    ``out``: a (T, 60) float array to fill (the run-time buffer passes its own row, so one
    state costs no allocation beyond a few temporaries)."""
    q = np.asarray(arrays["q"], dtype=float)
    rows = q.shape[0]
    x = np.empty((rows, STATE_DIM)) if out is None else out
    x[:, FEATURE_SLICES["q"]] = q
    x[:, FEATURE_SLICES["ee"]] = arrays["foot_pos_base"]
    np.divide(arrays["tau"], torque_limit, out=x[:, FEATURE_SLICES["tau"]])
    rpy = roll_pitch_yaw(arrays["base_quat_world"])
    yaw = rpy[:, 2:3]
    cos_y, sin_y = np.cos(yaw), np.sin(yaw)
    force_world = np.asarray(arrays["foot_force_world"], dtype=float).reshape(rows, 4, 3)
    in_contact = np.asarray(arrays["contact"], dtype=float) > 0.5
    force_heading = x[:, FEATURE_SLICES["lambda"]].reshape(rows, 4, 3)
    force_heading[..., 0] = cos_y * force_world[..., 0] + sin_y * force_world[..., 1]
    force_heading[..., 1] = cos_y * force_world[..., 1] - sin_y * force_world[..., 0]
    force_heading[..., 2] = force_world[..., 2]
    force_heading *= in_contact[..., None]
    x[:, FEATURE_SLICES["cdot"]] = arrays["base_twist_base"]
    delta_world = np.asarray(arrays["base_pos_world"], dtype=float) - anchor_pos_world
    anchor_yaw = np.asarray(anchor_yaw_rad, dtype=float)
    cos_a, sin_a = np.cos(anchor_yaw), np.sin(anchor_yaw)
    dc = x[:, FEATURE_SLICES["dc"]]
    dc[:, 0] = cos_a * delta_world[:, 0] + sin_a * delta_world[:, 1]
    dc[:, 1] = cos_a * delta_world[:, 1] - sin_a * delta_world[:, 0]
    dc[:, 2] = delta_world[:, 2]
    dc[:, 3:5] = rpy[:, :2]
    dc[:, 5] = wrap_angle(rpy[:, 2] - anchor_yaw)
    return x


def episode_features(arrays: Mapping[str, np.ndarray], torque_limit: float,
                     anchor: AnchorConfig | None = None) -> np.ndarray:
    """Raw (unstandardised) feature rows (T, 60) of an episode; the stream starts at row 0."""
    contact = np.asarray(arrays["contact"], dtype=float)
    pos_world = np.asarray(arrays["base_pos_world"], dtype=float)
    yaw = roll_pitch_yaw(arrays["base_quat_world"])[:, 2]
    tracker = AnchorTracker(anchor)
    anchor_index = np.empty(contact.shape[0], dtype=np.int64)
    last = 0
    for i in range(contact.shape[0]):
        if tracker.update(contact[i]):
            last = i
        anchor_index[i] = last
    return state_rows(arrays, pos_world[anchor_index], yaw[anchor_index], torque_limit)


def window_offsets(n_states: int = N_STATES, stride: int = STRIDE_TICKS) -> np.ndarray:
    """Row offsets of X_k relative to k (eq. 1): -r(N-1), ..., -r, 0."""
    return np.arange(-(n_states - 1) * stride, 1, stride)


def encoder_windows(features: np.ndarray, ks: np.ndarray, n_states: int = N_STATES,
                    stride: int = STRIDE_TICKS) -> np.ndarray:
    """Encoder windows X_k (len(ks), N, dim) of a (T, dim) feature array at rows ``ks``."""
    ks = np.asarray(ks, dtype=np.int64)
    if ks.size and ks.min() < (n_states - 1) * stride:
        raise ValueError(f"row {ks.min()} has less than {(n_states - 1) * stride} rows of history")
    return features[ks[:, None] + window_offsets(n_states, stride)[None, :]]


class FeatureBuffer:
    """Run-time path: one RobotState per 400 Hz tick in, the encoder window X_k out.

    ``push(state)`` appends x_k; once ``ready``, ``window()`` is X_k (N, 60) in feature units
    (rows r ticks apart, the newest last), available at every tick; ``due`` is True on the ticks
    where a new f_enc = 200 Hz sample has arrived (every r-th push), for a caller that encodes at
    f_enc only.
    """

    def __init__(self, torque_limit: float, n_states: int = N_STATES, stride: int = STRIDE_TICKS,
                 anchor: AnchorConfig | None = None) -> None:
        self.torque_limit = float(torque_limit)
        self.n_states = n_states
        self.stride = stride
        self.capacity = stride * (n_states - 1) + 1
        self._rows = np.zeros((self.capacity, STATE_DIM))
        self._count = 0
        self._tracker = AnchorTracker(anchor)
        self._anchor_pos_world = np.zeros(3)
        self._anchor_yaw_rad = 0.0

    @property
    def count(self) -> int:
        """States pushed since construction or the last ``reset``."""
        return self._count

    @property
    def ready(self) -> bool:
        return self._count >= self.capacity

    @property
    def anchor_pos_world(self) -> np.ndarray:
        """Origin of the current control frame (the base position at the last anchor) [m]."""
        return self._anchor_pos_world.copy()

    @property
    def due(self) -> bool:
        return self.ready and (self._count - self.capacity) % self.stride == 0

    def reset(self) -> None:
        """Forget the history (the next state re-anchors the control frame)."""
        self._count = 0
        self._tracker = AnchorTracker(self._tracker.config)

    def push(self, state: Any) -> np.ndarray:
        """Append the feature row of a RobotState (or anything with its fields); return it."""
        arrays = {name: np.asarray(getattr(state, name), dtype=float)[None] for name in
                  STATE_FIELDS}
        if self._tracker.update(arrays["contact"][0]):
            self._anchor_pos_world = arrays["base_pos_world"][0].copy()
            self._anchor_yaw_rad = float(roll_pitch_yaw(arrays["base_quat_world"])[0, 2])
        slot = self._count % self.capacity
        state_rows(arrays, self._anchor_pos_world[None], np.array([self._anchor_yaw_rad]),
                   self.torque_limit, out=self._rows[slot:slot + 1])
        self._count += 1
        return self._rows[slot]

    def latest(self, rows: int = 1) -> np.ndarray:
        """The last ``rows`` feature rows at 400 Hz (oldest first)."""
        rows = min(rows, self._count, self.capacity)
        idx = (np.arange(self._count - rows, self._count)) % self.capacity
        return self._rows[idx]

    def window(self) -> np.ndarray:
        """X_k (N, 60): N rows r ticks apart ending at the newest one (eq. 1)."""
        if not self.ready:
            raise RuntimeError(f"need {self.capacity} states, have {self._count}")
        ticks = self._count - 1 + window_offsets(self.n_states, self.stride)
        return self._rows[ticks % self.capacity]


def _std_floor() -> np.ndarray:
    """Smallest std a feature is standardised with, in its own units (ours).

    The expert's base barely moves out of plane: in the ANYmal B dataset the std of v_z, w_x,
    w_y is 3-5 mm/s or mrad/s, of base height and roll/pitch in the control frame ~1 mm / 1 mrad.
    Standardised with those, the few cm/s of vertical velocity any other planner's first step
    produces are 10-100 sigma and the encoder's posterior leaves the data manifold. Each feature's
    std is floored at a deviation that is physically small for a walking robot instead.
    """
    floor = np.empty(STATE_DIM)
    floor[FEATURE_SLICES["q"]] = 0.02  # rad
    floor[FEATURE_SLICES["ee"]] = 0.01  # m
    floor[FEATURE_SLICES["tau"]] = 0.02  # of the torque limit
    floor[FEATURE_SLICES["lambda"]] = 5.0  # N
    floor[48:51] = 0.05  # m/s, base linear velocity
    floor[51:54] = 0.2  # rad/s, base angular velocity
    floor[54:57] = 0.02  # m, base position in the control frame
    floor[57:60] = 0.03  # rad, roll, pitch, relative yaw
    return floor


STD_FLOOR = _std_floor()


@dataclass(frozen=True)
class FeatureStats:
    """Per-feature mean and std of the training set (feature units); standardises rows."""

    mean: np.ndarray
    std: np.ndarray

    @classmethod
    def from_rows(cls, rows: np.ndarray, std_floors: bool = True) -> FeatureStats:
        """Mean and std of ``rows``, each std at least its feature's ``STD_FLOOR`` (without
        ``std_floors``: the data's own std, as the paper standardises)."""
        rows = np.asarray(rows, dtype=np.float64)
        std = rows.std(axis=0)
        return cls(rows.mean(axis=0), np.maximum(std, STD_FLOOR) if std_floors else std)

    def standardise(self, rows: np.ndarray) -> np.ndarray:
        return (rows - self.mean) / self.std

    def unstandardise(self, rows: np.ndarray) -> np.ndarray:
        return rows * self.std + self.mean
