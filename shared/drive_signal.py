"""The drive signal z[d] = A sin^3(phi) and its phase dynamics (paper §III-A, eqs. 7-9).

Period (ours, exact): phi advancing by pi is one swing of one diagonal pair, so with a swing
duration ``swing_s`` the phase advances by 2 pi / T_ticks per tick with T_ticks = 2 swing_s f_c
(f_c = 400 Hz): a swing lasts swing_s f_c ticks (phi from k pi to (k+1) pi; the drive is positive
while phi is in (0, pi) mod 2 pi and negative in (pi, 2 pi)). At every multiple of pi the phase
is held for eps = round(stance_s f_c) ticks (eq. 8), the full-support time eps / f_c.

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

CONTROL_RATE_HZ = 400.0  # f_c
_FRACTION_EPS = 1e-9  # a fraction this close to 1 has reached the next multiple of pi


def swing_ticks(swing_s: float, rate_hz: float = CONTROL_RATE_HZ) -> float:
    """Ticks for phi to advance by pi (one pair's swing), T_ticks / 2."""
    return swing_s * rate_hz


def hold_ticks(stance_s: float, rate_hz: float = CONTROL_RATE_HZ) -> int:
    """Stance counter limit eps_k (eq. 8): full-support ticks at each multiple of pi."""
    return max(0, round(stance_s * rate_hz))


@dataclass
class DriveState:
    """Phase phi = pi (half_cycles + fraction), fraction in [0, 1); stance counter k_eps."""

    half_cycles: int = 0
    fraction: float = 0.0
    stance_count: int = 0


class DriveSignal:
    """The drive signal generator; one ``step`` per control tick."""

    def __init__(self, rate_hz: float = CONTROL_RATE_HZ) -> None:
        self.rate_hz = rate_hz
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

    def step(self, swing_s: float, stance_s: float, amplitude: float) -> float:
        """z_k = A sin^3(phi_k) (eq. 7), then phi_k -> phi_{k+1} (eqs. 8, 9)."""
        if swing_s <= 0.0:
            raise ValueError(f"swing_s must be positive, got {swing_s}")
        self.value = amplitude * self.sin_phase() ** 3
        s = self.state
        if s.fraction == 0.0 and s.stance_count < hold_ticks(stance_s, self.rate_hz):
            s.stance_count += 1
        else:
            s.stance_count = 0
            s.fraction += 1.0 / swing_ticks(swing_s, self.rate_hz)  # 2 pi / T_ticks, over pi
            if s.fraction >= 1.0 - _FRACTION_EPS:  # reached or jumped over (k+1) pi: clamp
                s.half_cycles += 1
                s.fraction = 0.0
        return self.value
