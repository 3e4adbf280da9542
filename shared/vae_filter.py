"""Low-pass filter of the latent trajectory (paper §III-B, §IV-C: 2nd-order Butterworth, 10 Hz)."""

from __future__ import annotations

import numpy as np
from scipy import signal

from vaeloco.shared.clock import CONTROL_RATE_HZ

CUTOFF_HZ = 10.0  # §IV-C


class LatentLowPass:
    """Per-dimension 2nd-order Butterworth low-pass, one ``step`` per control tick."""

    def __init__(self, dims: int, cutoff_hz: float = CUTOFF_HZ,
                 rate_hz: float = CONTROL_RATE_HZ) -> None:
        b, a = signal.butter(2, cutoff_hz, fs=rate_hz)
        self.b, self.a = b, a
        self._zi_unit = signal.lfilter_zi(b, a)  # steady state for a unit input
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
