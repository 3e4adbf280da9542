"""The gait phase written into the latent dims in quadrature with the drive (ours, §III-A extended).

The paper overwrites z[d] alone and leaves every other dim to the encoder. In the shipped
checkpoints (20k-32k training steps, paper: 1e6) the trot lives on a circle: besides the drive
dim d, the active dims (posterior variance < 0.5) oscillate at the gait frequency at ~pi/2 from
it (l6: dims 0 and 3 at -1.60 / +1.59 rad, amplitudes 1.15 / 0.95; l125: dims 46 and 50), and the
decoder and contact predictor read the phase from all of them. Encoded from the last 0.4 s of
state, those quadrature dims lag a new cadence and hold the gait near the dataset's: with z[d]
alone the l6 model's measured swing at a commanded 0.35 s spread over 0.19-0.39 s (the regular
gait is lost at <= 0.35 s); with the quadrature dims written too it tracks 0.125-0.5 s
(BENCHMARKS.md).

Signal (from the checkpoint's :class:`shared.vae_model.LatentInfo`, the held-out trot's Fourier
coefficient of each dim at the gait frequency): for every phase dim j,
z[j] = centre_j + (A / A_data) s amplitude_j sin(phi + lag_j), phi the drive signal's phase
(pair A swinging in (0, pi)), s the drive sign (lag_j is measured against the data's z[d], which
is s sin(phi) at the gait frequency) and A / A_data the commanded amplitude over the dataset's,
so that amplitude 0 puts the latent at the orbit's centre (standing) like the drive.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vaeloco.shared.vae_model import LatentInfo

MIN_AMPLITUDE_FRACTION = 0.25  # a phase dim oscillates with >= this x the strongest other dim


@dataclass(frozen=True)
class LatentPhase:
    """The quadrature dims of a checkpoint and their oscillation in the dataset's trot."""

    dims: tuple[int, ...]
    centre: np.ndarray  # (len(dims),) mean posterior mean over the held-out trot
    amplitude: np.ndarray  # (len(dims),) amplitude at the gait frequency
    lag_rad: np.ndarray  # (len(dims),) phase relative to the drive dim
    data_amplitude: float  # the drive's amplitude in the dataset (A_data)
    drive_sign: float = 1.0  # +1: a positive z[d] - offset swings pair A

    @classmethod
    def from_latent(cls, latent: LatentInfo) -> LatentPhase:
        """The active dims other than the drive that oscillate at the gait frequency with at
        least MIN_AMPLITUDE_FRACTION of the strongest of them (none for an old checkpoint)."""
        extra = latent.extra
        needed = ("active_dims", "amplitude_at_gait_freq", "phase_rel_drive_rad", "centre")
        if not all(key in extra for key in needed):
            return cls((), np.zeros(0), np.zeros(0), np.zeros(0), latent.drive_amplitude,
                       latent.drive_sign)
        amplitude = np.asarray(extra["amplitude_at_gait_freq"], dtype=float)
        others = [int(j) for j in extra["active_dims"] if int(j) != latent.drive_dim]
        strongest = max((amplitude[j] for j in others), default=0.0)
        dims = tuple(j for j in others if amplitude[j] >= MIN_AMPLITUDE_FRACTION * strongest
                     and amplitude[j] > 0.0)
        index = list(dims)
        return cls(dims, np.asarray(extra["centre"], dtype=float)[index], amplitude[index],
                   np.asarray(extra["phase_rel_drive_rad"], dtype=float)[index],
                   latent.drive_amplitude, latent.drive_sign)

    def values(self, phase_rad: float, amplitude: float) -> np.ndarray:
        """z[dims] at drive phase ``phase_rad`` and drive amplitude ``amplitude`` (z units)."""
        scale = amplitude / self.data_amplitude if self.data_amplitude > 0.0 else 0.0
        return self.centre + scale * self.drive_sign * self.amplitude * np.sin(
            phase_rad + self.lag_rad)

    def write(self, z: np.ndarray, phase_rad: float, amplitude: float) -> None:
        """Overwrite the phase dims of ``z`` in place."""
        if self.dims:
            z[list(self.dims)] = self.values(phase_rad, amplitude)

