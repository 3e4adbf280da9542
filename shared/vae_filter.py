"""Low-pass filter of the latent trajectory (paper §III-B, §IV-C: 2nd-order Butterworth, 10 Hz)."""

from __future__ import annotations

import math

import numpy as np

from vaeloco.shared.clock import CONTROL_RATE_HZ

CUTOFF_HZ = 10.0  # §IV-C


def butterworth2(cutoff_hz: float, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """(b, a) of the digital 2nd-order Butterworth low-pass (bilinear transform, cut-off
    pre-warped): what ``scipy.signal.butter(2, cutoff_hz, fs=rate_hz)`` gives, without importing
    scipy.signal (a second of start-up for every planner process)."""
    if not 0.0 < cutoff_hz < rate_hz / 2.0:
        raise ValueError(f"cut-off {cutoff_hz} Hz must lie in (0, {rate_hz / 2.0}) Hz")
    k = math.tan(math.pi * cutoff_hz / rate_hz)
    norm = 1.0 / (1.0 + math.sqrt(2.0) * k + k * k)
    b0 = k * k * norm
    b = np.array([b0, 2.0 * b0, b0])
    a = np.array([1.0, 2.0 * (k * k - 1.0) * norm, (1.0 - math.sqrt(2.0) * k + k * k) * norm])
    return b, a


class LatentLowPass:
    """Per-dimension 2nd-order Butterworth low-pass, one ``step`` per control tick."""

    def __init__(self, dims: int, cutoff_hz: float = CUTOFF_HZ,
                 rate_hz: float = CONTROL_RATE_HZ) -> None:
        b, a = butterworth2(cutoff_hz, rate_hz)
        self.b, self.a = b, a
        # the state at rest on a unit input (unit DC gain: the output is the input)
        self._zi_unit = np.array([1.0 - b[0], b[2] - a[2]])
        self._state = np.zeros((2, dims))
        self._started = False

    def reset(self, z: np.ndarray | None = None) -> None:
        """Start at rest on ``z`` (or on the first input when None)."""
        if z is None:
            self._started = False
        else:
            self._state = self._zi_unit[:, None] * np.asarray(z, dtype=float)[None]
            self._started = True

    def step(self, z: np.ndarray) -> np.ndarray:
        """Filtered z for this tick (direct form II transposed)."""
        z = np.asarray(z, dtype=float)
        if not self._started:
            self.reset(z)
        b, a, s = self.b, self.a, self._state
        y = b[0] * z + s[0]
        s[0] = b[1] * z - a[1] * y + s[1]
        s[1] = b[2] * z - a[2] * y
        return y
