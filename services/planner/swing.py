"""Swing-foot trajectory: from lift-off to the foothold, rising to the step height.

Parameterised by the swing fraction s in [0, 1]. Horizontal: lift-off + (foothold - lift-off)
b(s) with the quintic b(s) = 10 s^3 - 15 s^4 + 6 s^5. Vertical: the same blend between the two
heights plus a bump h 64 s^3 (1 - s)^3, whose apex (s = 1/2) is exactly h. Position, velocity and
acceleration are continuous, with zero velocity and acceleration at lift-off and touch-down.
"""

from __future__ import annotations

import numpy as np


def _blend(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Quintic 0 -> 1 and its derivative d/ds."""
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s), 30.0 * s * s * (1.0 - s) ** 2


def _bump(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """16 s^2 (1 - s)^2 (apex 1 at s = 1/2) and its derivative d/ds."""
    return 16.0 * s * s * (1.0 - s) ** 2, 32.0 * s * (1.0 - s) * (1.0 - 2.0 * s)


def swing_foot(start_world: np.ndarray, target_world: np.ndarray, fraction: np.ndarray,
               height_m: float, fraction_rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Foot positions (N, 3) [m] and velocities (N, 3) [m/s] at swing fractions (N,).

    Args:
        start_world: (3,) foot position at lift-off.
        target_world: (3,) foothold.
        fraction: (N,) swing fractions, clipped to [0, 1].
        height_m: step height above the blend of the two end heights (paper §IV-A: 0.10 m).
        fraction_rate_hz: ds/dt = 1 / swing duration [1/s].
    """
    s = np.clip(np.asarray(fraction, dtype=float), 0.0, 1.0)
    blend, blend_rate = _blend(s)
    bump, bump_rate = _bump(s)
    delta = np.asarray(target_world, dtype=float) - np.asarray(start_world, dtype=float)
    pos = start_world + blend[:, None] * delta
    pos[:, 2] += height_m * bump
    vel = blend_rate[:, None] * delta
    vel[:, 2] += height_m * bump_rate
    return pos, vel * fraction_rate_hz
