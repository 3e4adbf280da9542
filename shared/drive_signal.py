"""The drive signal z[d] = A sin^3(phi) and its phase dynamics (paper §III-A, eqs. 7-9).

Period (ours, exact): phi advancing by pi is one swing of one diagonal pair: pair A (LF + RH)
while phi is in (0, pi) mod 2 pi (the drive is positive), pair B (RF + LH) in (pi, 2 pi) (negative).
At every multiple of pi the phase is held for a whole number of ticks (eq. 8).

Uncalibrated (``DriveSignal(rate_hz)``, eqs. 7-9 as written): with a swing duration ``swing_s``
the phase advances by pi / (swing_s f_c) per tick (f_c = 400 Hz; the period T_ticks = 2 swing_s
f_c), so phi takes swing_s to go from k pi to (k+1) pi, and it is held at k pi for
eps = round(stance_s f_c) ticks.

Calibrated (``DriveSignal(rate_hz, calibration)``, ours): a model's contact predictor calls pair A
in swing only once the drive value exceeds a small threshold b_A > 0 (pair B: below -b_B), and
all four feet in contact only for -e_B < value < e_A (e_p <= b_p; in between one foot of the pair
is lifted), found from the model (:class:`DriveCalibration`, ``shared.vae_latent.calibrate_drive``).
As sin^3 is flat at k pi, A sin^3(phi) stays below b_p for the first and last
phi_p = arcsin((b_p / A)^(1/3)) of each half-cycle, a fraction 1 - f_p of it with
f_p = 1 - 2 phi_p / pi (0.86-0.92 for the shipped models at the dataset amplitude), so the
uncalibrated signal predicts swings of f_p swing_s and full supports longer than stance_s by the
band crossing. The calibrated mapping makes the predicted timing the commanded one:

- rate: during pair p's half-cycle the phase advances by pi f_p / (swing_s f_c) per tick, so the
  half-cycle lasts swing_s / f_p and its predicted swing (phi from k pi + phi_p to
  (k+1) pi - phi_p) lasts exactly swing_s;
- hold: at k pi between the ending pair q and the next pair p the drive is inside the full-support
  band for (1 - g_q) / (2 f_q) swing_s before it and (1 - g_p) / (2 f_p) swing_s after it, with
  g_p = 1 - 2 arcsin((e_p / A)^(1/3)) / pi; the hold is what remains of stance_s,
  eps = max(0, round(stance_s f_c - those crossing ticks)).
  Full support is then stance_s, or the crossing time when stance_s is shorter (0.04-0.06 s at
  swing 0.5 s for the shipped models; the paper's robot also kept ~19 ms of full support at
  stance 0, §VI-E). The ticks with one foot of a pair lifted (between e_p and b_p, ~2-3 % of the
  time) come on top: the half period is swing_s + stance_s + those.

f_p depends on the amplitude (a larger A leaves the band sooner) and is recomputed every tick; it
is floored at :data:`MIN_SWING_FRACTION` (reached only for A < 2.9 b_p, a few hundredths in z
units), and is 1 (uncalibrated) for a pair without a threshold. The thresholds are measured with
the other latent dims at z_nominal, i.e. for open-loop decoding; where the other dims are
inferred (the planner's closed loop) the band can differ, and the calibration is an estimate.

A step that would jump over the next multiple of pi is clamped to it (the phase is stored as a
whole number of half-cycles plus a fraction, so "phi mod pi = 0" is exact, never a float test).
Parameters may change at any tick, mid-swing included: the remaining part of the swing runs at
the new rate and the phase stays continuous; a changed stance applies to the current hold.

Tick semantics: ``step(swing_s, stance_s, amplitude)`` returns z_k = A_k sin^3(phi_k) for the
current tick, then advances phi_k -> phi_{k+1} with this tick's parameters (eqs. 8, 9). A new
signal starts at phi = 0, in a hold.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from vaeloco.shared.clock import CONTROL_RATE_HZ

_FRACTION_EPS = 1e-9  # a fraction this close to 1 has reached the next multiple of pi
MIN_SWING_FRACTION = 0.5  # floor of the calibrated swing fraction f_p (tiny amplitudes)


def swing_ticks(swing_s: float, rate_hz: float = CONTROL_RATE_HZ) -> float:
    """Ticks for phi to advance by pi (one pair's swing) uncalibrated, T_ticks / 2."""
    return swing_s * rate_hz


def hold_ticks(stance_s: float, rate_hz: float = CONTROL_RATE_HZ) -> int:
    """Stance counter limit eps_k (eq. 8): full-support ticks at each multiple of pi."""
    return max(0, round(stance_s * rate_hz))


def outside_fraction(threshold: float, amplitude: float) -> float:
    """Fraction of a half-cycle (phi from k pi to (k+1) pi) where |A sin^3(phi)| > threshold:
    1 - 2 arcsin((threshold / A)^(1/3)) / pi (1 for threshold <= 0, 0 for A <= threshold)."""
    a = abs(amplitude)
    if not threshold > 0.0:
        return 1.0
    if a <= threshold:
        return 0.0
    return 1.0 - 2.0 * math.asin((threshold / a) ** (1.0 / 3.0)) / math.pi


@dataclass(frozen=True)
class DriveCalibration:
    """A model's predicted contact phases along the drive value v = A sin^3(phi) (before offset
    and sign; the other latent dims at the checkpoint's z_nominal): pair A in swing for
    v > ``swing_threshold_a``, pair B for v < -``swing_threshold_b``, all four feet in contact
    for -``support_edge_b`` < v < ``support_edge_a`` (edges <= thresholds; in between one foot
    of the pair is lifted)."""

    swing_threshold_a: float
    swing_threshold_b: float
    support_edge_a: float
    support_edge_b: float

    def swing_fraction(self, pair: int, amplitude: float) -> float:
        """f_p: fraction of pair p's half-cycle predicted in swing, floored at
        MIN_SWING_FRACTION (1 for a pair without a threshold)."""
        b = self.swing_threshold_a if pair == 0 else self.swing_threshold_b
        return 1.0 if not b > 0.0 else max(MIN_SWING_FRACTION, outside_fraction(b, amplitude))

    def crossing_ticks(self, ending_pair: int, next_pair: int, swing_s: float,
                       amplitude: float, rate_hz: float = CONTROL_RATE_HZ) -> float:
        """Ticks the calibrated drive spends inside the full-support band around a multiple of
        pi, the hold apart: the end of ``ending_pair``'s half-cycle (swing_s / f_q ticks long)
        and the start of ``next_pair``'s."""
        ticks = 0.0
        for pair in (ending_pair, next_pair):
            edge = self.support_edge_a if pair == 0 else self.support_edge_b
            inside = 1.0 - outside_fraction(edge, amplitude)
            ticks += swing_ticks(swing_s, rate_hz) * inside / (2.0 * self.swing_fraction(
                pair, amplitude))
        return ticks


@dataclass
class DriveState:
    """Phase phi = pi (half_cycles + fraction), fraction in [0, 1); stance counter k_eps."""

    half_cycles: int = 0
    fraction: float = 0.0
    stance_count: int = 0


class DriveSignal:
    """The drive signal generator; one ``step`` per control tick. ``calibration`` None: eqs. 7-9
    as written; a :class:`DriveCalibration`: the calibrated mapping (module docstring)."""

    def __init__(self, rate_hz: float = CONTROL_RATE_HZ,
                 calibration: DriveCalibration | None = None) -> None:
        self.rate_hz = rate_hz
        self.calibration = calibration
        self.state = DriveState()
        self.value = 0.0

    def reset(self) -> None:
        self.state = DriveState()
        self.value = 0.0

    @property
    def phase_rad(self) -> float:
        """phi wrapped to [0, 2 pi)."""
        return math.pi * ((self.state.half_cycles % 2) + self.state.fraction)

    @property
    def phase_unwrapped_rad(self) -> float:
        return math.pi * (self.state.half_cycles + self.state.fraction)

    @property
    def holding(self) -> bool:
        """phi is at a multiple of pi (full support)."""
        return self.state.fraction == 0.0

    @property
    def swing_pair(self) -> int:
        """Which pair the phase is in: 0 while phi in (0, pi) mod 2 pi, 1 in (pi, 2 pi)."""
        return self.state.half_cycles % 2

    def sin_phase(self) -> float:
        """sin(phi), exactly 0 at multiples of pi."""
        sign = -1.0 if self.state.half_cycles % 2 else 1.0
        return sign * math.sin(math.pi * self.state.fraction)

    def hold_limit(self, swing_s: float, stance_s: float, amplitude: float) -> int:
        """Hold ticks at the current multiple of pi: eps = round(stance_s f_c), less the band
        crossing around it when calibrated."""
        if self.calibration is None:
            return hold_ticks(stance_s, self.rate_hz)
        pair = self.swing_pair  # the half-cycle that starts at this multiple of pi
        crossing = self.calibration.crossing_ticks(1 - pair, pair, swing_s, amplitude,
                                                   self.rate_hz)
        return max(0, round(stance_s * self.rate_hz - crossing))

    def rate_per_tick(self, swing_s: float, amplitude: float) -> float:
        """Advance of phi / pi per tick: 1 / (swing_s f_c), times f_p when calibrated."""
        rate = 1.0 / swing_ticks(swing_s, self.rate_hz)  # 2 pi / T_ticks, over pi
        if self.calibration is not None:
            rate *= self.calibration.swing_fraction(self.swing_pair, amplitude)
        return rate

    def step(self, swing_s: float, stance_s: float, amplitude: float) -> float:
        """z_k = A sin^3(phi_k) (eq. 7), then phi_k -> phi_{k+1} (eqs. 8, 9)."""
        if swing_s <= 0.0:
            raise ValueError(f"swing_s must be positive, got {swing_s}")
        self.value = amplitude * self.sin_phase() ** 3
        s = self.state
        if s.fraction == 0.0 and s.stance_count < self.hold_limit(swing_s, stance_s, amplitude):
            s.stance_count += 1
        else:
            s.stance_count = 0
            s.fraction += self.rate_per_tick(swing_s, amplitude)
            if s.fraction >= 1.0 - _FRACTION_EPS:  # reached or jumped over (k+1) pi: clamp
                s.half_cycles += 1
                s.fraction = 0.0
        return self.value
