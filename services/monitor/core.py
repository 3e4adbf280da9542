"""Monitor core: the ELBO of the live state stream, disturbance detection and the cadence response
(paper §III-C, §V-H). No I/O.

What is compared with what
--------------------------
The ELBO is the VAE's own training objective (eq. 5) with beta = 1, evaluated on one sample of
the live stream, exactly as a training sample is built (``vaeloco.train``):

* sample k: encoder window X_k (N = 80 feature rows, 2 ticks apart, ending at tick k, from the
  same :class:`vaeloco.shared.features.FeatureBuffer` the planner uses), action a_k = the operator's
  effective (vx, vy, wz) at tick k;
* posterior q(z | X_k) = N(mu_k, exp(logvar_k)); z = mu_k (the posterior mean, no sampling: the
  value is deterministic and the planner also decodes the mean);
* prediction: decoder(mu_k, a_k) = rows for ticks k, k+1, ..., k+19 (row 0 is the current state,
  rows 1..19 the next M = 19 states at 400 Hz);
* realised: the feature rows the robot actually produced at ticks k..k+19 (each row in the control
  frame in effect at its own tick, as in training), standardised with the checkpoint's statistics;
* recon = sum over the 60 features of the squared error, averaged over the 20 rows (the model's
  ``mse_reduction``; "row" for the shipped models), KL = KL[q(z|X_k) || N(0, I)] summed over the
  latent dims, ELBO = recon + beta KL. (This is the *negative* evidence lower bound, the loss the
  paper plots: larger means less like the training data.)

Latency: the realised row k+19 exists only at tick k+19, so the ELBO of sample k is known
19 ticks = 47.5 ms after its window closed. The published :class:`~shared.messages.Elbo` carries
``k`` = the tick at which it became known (the newest realised state it uses), so an ELBO stream
lines up causally with the state stream: Elbo ``k`` is the sample whose window ended at
``k - 19``. A push that starts at tick p changes the realised rows from p on, so the first ELBO
that can see it is the one known at tick p (its last realised row); its KL term only sees the
push from tick p + 19 on. Detection latency is therefore set by how fast the push shows in the
last rows of the prediction error, not by the 47.5 ms bookkeeping delay.

Rate (ours): a sample every ``every_ticks`` = 2 ticks (200 Hz, the encoder's own f_enc: the window
gains a new sample every 2 ticks), which halves the cost (one encode + one decode ~ 0.3-0.6 ms on
one thread) for at most 2.5 ms of extra detection latency.

Detection and response: a sample is ``disturbed`` when its ELBO is above the threshold while the
monitor is armed (walking, amplitude > 0, and ``warmup_s`` after the window filled or walking
started). The first disturbed sample after a quiet spell emits a DisturbanceEvent ``start``; an
``end`` follows once the ELBO has stayed at or below the threshold for ``end_hold_s``. Each
``start`` (unless ``respond`` is off) emits a GaitOverride that sets the swing duration to
``response_swing_factor`` x the nominal swing (paper: 250 -> 125 ms) for ``response_duration_s``
= 1.5 s; the operator merges it and lets it expire. A start while our override is still active
does not extend it. The nominal swing is the operator's swing seen while no override of ours is
active (nor in the 0.5 s after it, while the operator ramps back), so the response never
compounds.

Threshold: ``MonitorConfig.threshold`` if given, else the calibration stored beside the
checkpoint (``monitor.json``, written by ``vaeloco calibrate``), else the paper's real-robot value
11.0 (§V-H). A model trained on one trot (swing 0.5 s) finds other cadences less likely, so the
nominal ELBO depends on the swing duration (the expert walking 2 min with random twists: p50 6.5,
max 77 at 0.5 s; p50 62, max 216 at 0.25 s): the file holds one threshold per calibrated walking
mode and the monitor uses the one whose swing is nearest the nominal swing (the operator's,
outside our own override). A mode is also walking in place or moving (calibrated with twist
commands): turning and walking raise the nominal ELBO further (the VAE at 0.25 s: max 125 in
place, 771 with the dataset's random twists), so while a twist is commanded the monitor takes
the nearest moving mode (and for MOVING_HOLD_S after it), in place the nearest in-place one
(either kind when only one exists).
"""

from __future__ import annotations

import json
import logging
import math
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vaeloco.shared.features import FeatureBuffer
from vaeloco.shared.messages import DisturbanceEvent, Elbo, GaitOverride, GaitParams, RobotState
from vaeloco.shared.model_paths import (
    DEFAULT_MODEL,  # the planner's VAE (§III-C)
    file_sha256,
)
from vaeloco.shared.robots import ROBOT_SPECS
from vaeloco.shared.vae_model import VaeModel, load_model

log = logging.getLogger("vaeloco.monitor")

CALIBRATION_NAME = "monitor.json"  # beside the checkpoint
CALIBRATION_FORMAT = "vaeloco.monitor/1"
PAPER_THRESHOLD = 11.0  # §V-H: the ELBO threshold of the push experiments on the real robot
MIN_SWING_S = 0.1  # GaitOverride's lower bound
# ours: after our override expires the operator ramps the swing back (2 s/s: 0.125 s for
# 0.25 s); the nominal swing is not re-read before this
NOMINAL_SETTLE_S = 0.5


@dataclass(frozen=True)
class MonitorConfig:
    """What the monitor computes and how it responds (times in s)."""

    model_path: Path = DEFAULT_MODEL  # the planner's model (§III-C: the same VAE)
    threshold: float | None = None  # None: calibration file, else PAPER_THRESHOLD (§V-H)
    beta: float = 1.0  # §III-C: the ELBO of eq. 5 with beta = 1
    every_ticks: int = 2  # ours: one sample per 2 ticks = f_enc (200 Hz)
    warmup_s: float = 1.0  # ours: armed this long after the window filled / walking started
    end_hold_s: float = 0.1  # ours: ELBO at or below the threshold this long ends a disturbance
    respond: bool = True  # False: detect only (the constant-cadence comparison, §V-H)
    response_swing_factor: float = 0.5  # §V-H: swing 250 -> 125 ms
    response_duration_s: float = 1.5  # ours: several recovery steps at the halved swing
    require_walking: bool = True  # disarmed while the gait's amplitude is 0 (standing)

    def __post_init__(self) -> None:
        if self.every_ticks < 1:
            raise ValueError(f"every_ticks must be >= 1, got {self.every_ticks}")
        if not 0.0 < self.response_swing_factor <= 1.0:
            raise ValueError("response_swing_factor must be in (0, 1]")
        if not 0.0 < self.response_duration_s <= 60.0:
            raise ValueError("response_duration_s must be in (0, 60]")
        if self.threshold is not None and not math.isfinite(self.threshold):
            raise ValueError(f"threshold must be finite, got {self.threshold}")


# ------------------------------------------------------------------------------------------
# Calibration file
# ------------------------------------------------------------------------------------------

def calibration_path(model_path: Path) -> Path:
    """Where the threshold of a checkpoint lives: ``monitor.json`` beside it."""
    return Path(model_path).parent / CALIBRATION_NAME


def load_calibration(model_path: Path) -> dict[str, Any] | None:
    """The calibration beside ``model_path`` (None if there is none or it is unreadable)."""
    path = calibration_path(model_path)
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        log.warning("%s unreadable (%s): ignored", path, exc)
        return None
    if data.get("format") != CALIBRATION_FORMAT or not isinstance(
            data.get("threshold"), int | float) or not math.isfinite(data["threshold"]):
        log.warning("%s is not a %s file with a finite threshold: ignored", path,
                    CALIBRATION_FORMAT)
        return None
    return data


MOVING_TWIST = 1e-3  # |vx|, |vy| [m/s] or |wz| [rad/s] above this: a twist is commanded
# Ours: after the twist command goes back to zero the moving threshold stays this long: the
# encoder window (0.4 s) and the prediction (47.5 ms) still hold the moving gait, and the
# operator ramps the twist down.
MOVING_HOLD_S = 1.0


@dataclass(frozen=True)
class ThresholdMode:
    """One calibrated walking mode: its nominal swing, whether it walked with twist commands."""

    swing_s: float
    moving: bool
    threshold: float


def is_moving(gait: GaitParams) -> bool:
    """A twist is commanded (the robot walks or turns, not in place)."""
    return max(abs(gait.vx), abs(gait.vy), abs(gait.wz)) > MOVING_TWIST


def calibrated_modes(data: dict[str, Any], robot: str | None = None) -> list[ThresholdMode]:
    """The walking modes a calibration file holds (moving: calibrated with twist commands); of
    ``robot`` only, when the file has modes of that robot."""
    entries = [m for m in data.get("modes", []) if isinstance(m, dict) and "threshold" in m]
    entries = [m for m in entries if m.get("robot") == robot] or entries
    modes = [ThresholdMode(float(m["walking"]["gait"]["swing_s"]),
                           m["walking"].get("commands", "random") != "none", float(m["threshold"]))
             for m in entries]
    if not modes:
        walking = data.get("walking", {})
        modes = [ThresholdMode(float(walking.get("gait", {}).get("swing_s", 0.5)),
                               walking.get("commands", "random") != "none",
                               float(data["threshold"]))]
    return modes


def resolve_threshold(config: MonitorConfig,
                      robot: str | None = None) -> tuple[list[ThresholdMode], str]:
    """(the calibrated walking modes, where they came from): the config's threshold for every
    mode, the calibration file's (``robot``'s modes where it has them), or the paper's."""
    if config.threshold is not None:
        return [ThresholdMode(0.0, False, float(config.threshold))], "config"
    data = load_calibration(config.model_path)
    if data is None:
        log.warning("no calibration beside %s: using the paper's threshold %.1f "
                    "(run `vaeloco calibrate`)", config.model_path, PAPER_THRESHOLD)
        return [ThresholdMode(0.0, False, PAPER_THRESHOLD)], "paper"
    source = str(calibration_path(config.model_path).name)
    sha = data.get("model_sha256")
    if sha and Path(config.model_path).exists() and sha != file_sha256(Path(config.model_path)):
        log.warning("%s was calibrated for another version of %s: recalibrate", source,
                    config.model_path)
        source += " (stale: model changed)"
    return calibrated_modes(data, robot), source


def threshold_for(modes: list[ThresholdMode], swing_s: float, moving: bool = False) -> float:
    """The threshold of the calibrated mode of the same kind (moving or in place) whose swing is
    nearest ``swing_s``; of either kind when none is of that kind."""
    same_kind = [m for m in modes if m.moving == moving] or modes
    return min(same_kind, key=lambda m: abs(m.swing_s - swing_s)).threshold


# ------------------------------------------------------------------------------------------
# The core
# ------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ElboSample:
    """One evaluated sample: window tick, the tick it became known, and its terms."""

    window_k: int  # the encoder window X_k ended here; prediction rows are ticks window_k + i
    k: int  # known at this tick (window_k + horizon - 1)
    elbo: float
    kl: float
    recon: float
    disturbed: bool
    armed: bool


@dataclass
class MonitorOutput:
    """What one tick produced (each None when there is nothing to send)."""

    elbo: Elbo | None = None
    event: DisturbanceEvent | None = None
    override: GaitOverride | None = None
    sample: ElboSample | None = None


@dataclass
class _Pending:
    mu: np.ndarray
    logvar: np.ndarray
    prediction: np.ndarray  # standardised (horizon, dim)


def kl_unit_normal(mu: np.ndarray, logvar: np.ndarray) -> float:
    """KL[N(mu, exp(logvar)) || N(0, I)] summed over the dims."""
    return float(-0.5 * np.sum(1.0 + logvar - mu * mu - np.exp(logvar)))


class MonitorCore:
    """Feed every tick's RobotState (in order) with the gait in effect; see the module docstring."""

    def __init__(self, config: MonitorConfig | None = None, robot: str = "anymal_b",
                 model: VaeModel | None = None) -> None:
        self.config = config or MonitorConfig()
        self.robot = robot
        self.model = model or load_model(self.config.model_path)
        self.threshold_modes, self.threshold_source = resolve_threshold(self.config, robot)
        self.threshold = self.threshold_modes[0].threshold
        self._nominal_moving = False
        self._moving_until_s = -math.inf  # the moving threshold holds until then
        cfg = self.model.config
        self.horizon = cfg.horizon
        self._row_divisor = {"row": cfg.horizon, "mean": cfg.horizon * cfg.state_dim}.get(
            cfg.mse_reduction, 1)
        self.features = FeatureBuffer(ROBOT_SPECS[robot].torque_limit_nm, cfg.n_states,
                                      cfg.stride, self.model.anchor)
        self._pending: deque[tuple[int, _Pending]] = deque()
        self._last_k: int | None = None
        self._elbo_seq = 0
        self._event_seq = 0
        self._override_seq = 0
        self._armed_since_s: float | None = None
        self._disturbed = False
        self._quiet_since_s: float | None = None
        self._override_until_s = -math.inf
        self._nominal_swing_s: float | None = None
        self.gaps = 0  # discontinuities in the tick stream (history dropped each time)
        self.last_sample: ElboSample | None = None

    @property
    def latency_ticks(self) -> int:
        """Ticks between the end of a sample's window and the tick its ELBO is known (19)."""
        return self.horizon - 1

    @property
    def disturbed(self) -> bool:
        """Inside a disturbance (between a ``start`` and its ``end`` event)."""
        return self._disturbed

    def override_active(self, t_s: float) -> bool:
        return t_s < self._override_until_s

    def reset(self) -> None:
        """Forget the history (a gap in the stream, a sim reset)."""
        self.features.reset()
        self._pending.clear()
        self._last_k = None
        self._armed_since_s = None
        self._disturbed = False
        self._quiet_since_s = None
        self._moving_until_s = -math.inf  # a new window is judged only after the warm-up anyway

    # --------------------------------------------------------------------------------------
    def evaluate(self, window_raw: np.ndarray, action: np.ndarray) -> _Pending:
        """Encode one window (feature units) and decode its prediction (standardised)."""
        mu, logvar = self.model.encode_raw(window_raw)
        prediction = self.model.decode(mu, action)
        return _Pending(mu.astype(np.float64), logvar.astype(np.float64),
                        prediction.astype(np.float64))

    def terms(self, pending: _Pending, realised_raw: np.ndarray) -> tuple[float, float, float]:
        """(elbo, kl, recon) of a prediction against the realised rows (feature units)."""
        realised = self.model.standardise(realised_raw)
        recon = float(np.square(pending.prediction - realised).sum() / self._row_divisor)
        kl = kl_unit_normal(pending.mu, pending.logvar)
        return recon + self.config.beta * kl, kl, recon

    def _update_armed(self, t_s: float, gait: GaitParams) -> bool:
        walking = gait.amplitude > 0.0 or not self.config.require_walking
        if not (walking and self.features.ready):
            self._armed_since_s = None
            return False
        if self._armed_since_s is None:
            self._armed_since_s = t_s
        return t_s - self._armed_since_s >= self.config.warmup_s

    def step(self, state: RobotState, gait: GaitParams) -> MonitorOutput:
        """One tick. Raises ValueError (changing nothing) for a state that goes back in time."""
        if self._last_k is not None and state.k <= self._last_k:
            raise ValueError(f"state for tick {state.k} after tick {self._last_k}")
        if self._last_k is not None and state.k != self._last_k + 1:
            self.gaps += 1
            log.warning("monitor: ticks %d..%d missing: history dropped", self._last_k + 1,
                        state.k - 1)
            self.reset()
        self._last_k = state.k
        t_s = float(state.t)
        if t_s >= self._override_until_s + NOMINAL_SETTLE_S or self._nominal_swing_s is None:
            if is_moving(gait):
                self._moving_until_s = t_s + MOVING_HOLD_S
            moving = t_s < self._moving_until_s
            if gait.swing_s != self._nominal_swing_s or moving != self._nominal_moving:
                self.threshold = threshold_for(self.threshold_modes, gait.swing_s, moving)
            self._nominal_swing_s = gait.swing_s
            self._nominal_moving = moving
        self.features.push(state)
        armed = self._update_armed(t_s, gait)
        out = MonitorOutput()
        if self.features.ready and (self.features.count - self.features.capacity) \
                % self.config.every_ticks == 0:
            action = np.array([gait.vx, gait.vy, gait.wz])
            self._pending.append((state.k, self.evaluate(self.features.window(), action)))
        window_k = state.k - self.latency_ticks
        while self._pending and self._pending[0][0] < window_k:
            self._pending.popleft()  # cannot happen in order; kept for safety
        if not self._pending or self._pending[0][0] != window_k:
            return out
        _, pending = self._pending.popleft()
        elbo, kl, recon = self.terms(pending, self.features.latest(self.horizon))
        disturbed = armed and elbo > self.threshold
        sample = ElboSample(window_k, state.k, elbo, kl, recon, disturbed, armed)
        self.last_sample = out.sample = sample
        self._elbo_seq += 1
        out.elbo = Elbo(k=state.k, seq=self._elbo_seq, elbo=elbo, kl=kl, recon=recon,
                        threshold=self.threshold, disturbed=disturbed)
        self._events(out, sample, t_s)
        return out

    def _events(self, out: MonitorOutput, sample: ElboSample, t_s: float) -> None:
        if sample.disturbed:
            self._quiet_since_s = None
            if not self._disturbed:
                self._disturbed = True
                self._event_seq += 1
                out.event = DisturbanceEvent(k=sample.k, seq=self._event_seq, kind="start",
                                             elbo=sample.elbo)
                if self.config.respond and not self.override_active(t_s):
                    out.override = self._override(t_s)
            return
        if not self._disturbed:
            return
        if self._quiet_since_s is None:
            self._quiet_since_s = t_s
        if t_s - self._quiet_since_s >= self.config.end_hold_s or not sample.armed:
            self._disturbed = False
            self._quiet_since_s = None
            self._event_seq += 1
            out.event = DisturbanceEvent(k=sample.k, seq=self._event_seq, kind="end",
                                         elbo=sample.elbo)

    def _override(self, t_s: float) -> GaitOverride:
        swing = max(MIN_SWING_S, self.config.response_swing_factor * self._nominal_swing_s)
        self._override_seq += 1
        self._override_until_s = t_s + self.config.response_duration_s
        return GaitOverride(seq=self._override_seq, swing_s=swing,
                            expiry_s=self.config.response_duration_s)
