"""Finding the drive and trot dimensions of a trained VAE (paper §III-A, §V-A).

Input: the posterior of every tick of a held-out trot episode (consecutive 400 Hz windows) and
its contact schedule. Decisions (ours, documented in the card):

- active dims: mean posterior variance exp(logvar) below 0.5 (the KL leaves the others at the
  prior's 1: unused).
- drive dim d, ``criterion="contact"`` (default): the active dim whose posterior mean correlates
  best with the swinging pair (+1 LF+RH swing, -1 RF+LH swing, 0 full support), i.e. the dim the
  stance decision boundaries are perpendicular to (paper §V-B: "stance classification results
  mostly from this dimension"), which is what a sin^3 drive relies on. ``criterion="variance"``:
  the paper's rule, the dim with the smallest mean posterior variance (§III-A; the posterior
  variance, not the variance of the means, which is smallest for the unused dims). Both picks
  are stored (``extra["smallest_variance_dim"]``, ``extra["swing_corr"]``); in our pilot models
  they agree once trained, but mid-training the smallest-variance dim can be the quadrature one.
- gait frequency f: one over the mean time between swing onsets of LF (a full gait cycle).
- phases: each dim's Fourier coefficient at f over the steady trot (after the first swing).
- trot dim: among the other active dims that oscillate at f with at least a quarter of the
  largest amplitude, the one whose phase relative to d is closest to +-pi/2; its amplitude and
  phase at f and its mean (``extra["centre"]``) let a decoder inject the trot signal too.
- drive sign: positive drive = LF+RH (pair A) swinging; offset: mean z[d] over full-support ticks;
  amplitude: mean over swings of the peak |z[d] - offset|; z_nominal: the centre of the latent
  orbit, the mean posterior mean over whole gait cycles (its d entry = the offset). Measured: at
  the mean over the full-support ticks instead, the other dims sit between the two full-support
  clusters where the predictor is unsure, and the full-support band along d was 3x wider.
  Nominal window: of the windows in the middle of a full support after a pair-B swing (the
  drive's first swing is pair A), the one whose posterior mean is closest to the full-support
  mean (``extra["nominal_index"]``).
- :func:`centre_offset` then moves the offset to the middle of the band of z[d] (other dims at
  z_nominal) where the predictor says all four feet are in contact, so that the drive's holds at
  zero decode to full support with margin on both sides.
- :func:`calibrate_drive` finds the calibration of the drive mapping (``shared.drive_signal``):
  along z[d] = offset + sign v (other dims at z_nominal, the predictor's current tick) the
  smallest v > 0 from which on the predictor calls pair A in swing (both feet below 0.5), the
  same for -v and pair B, and the two edges of the band around v = 0 where all four feet are in
  contact (between an edge and a swing threshold one foot of the pair is lifted, the other not),
  each to 1e-6 by bisection.

Measured on the held-out episode (both shipped models): the dataset's z[d] is closer to a
square wave than to a sin^3. sign (z[d] - offset) is at its peak (1.44, the card's amplitude 1.6
being the mean of the per-swing maxima) at lift-off and again at touch-down, sags to 0.6 of it
mid-swing, and falls to zero within the first 20 of the 30 full-support ticks (at touch-down + 10
ticks it is still at half the peak: in the data the other dims tell full support too). Along
z[d] alone (other dims at z_nominal) the predictor's full-support band is narrow: pair A swings
above 0.014 / 0.017, pair B below -0.003 / -0.009 (l125 / l6), so a sin^3 drive of the dataset
amplitude stays inside it for 8-14 % of each half-cycle (the measured predicted swing of the
uncalibrated mapping: 0.87-0.90 of swing_s), which the calibrated drive mapping accounts for.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from vaeloco.shared.clock import CONTROL_RATE_HZ
from vaeloco.shared.vae import VaeNet
from vaeloco.shared.vae_model import LatentInfo

PAIR_A = (0, 3)  # LF, RH
PAIR_B = (1, 2)  # RF, LH


@torch.inference_mode()
def posterior(net: VaeNet, windows: np.ndarray, batch: int = 1024) -> tuple[np.ndarray, np.ndarray]:
    """Posterior mean and log-variance (T, latent) of standardised windows (T, N, dim)."""
    device = next(net.parameters()).device
    mus, logvars = [], []
    for start in range(0, len(windows), batch):
        x = torch.as_tensor(windows[start:start + batch], dtype=torch.float32, device=device)
        mu, logvar = net.encode(x)
        mus.append(mu.cpu().numpy())
        logvars.append(logvar.cpu().numpy())
    return np.concatenate(mus).astype(np.float64), np.concatenate(logvars).astype(np.float64)


def swing_sign(contact: np.ndarray) -> np.ndarray:
    """+1 while pair A (LF, RH) swings, -1 while pair B swings, 0 otherwise; contact (T, 4)."""
    c = contact > 0.5
    a_swing = ~c[:, PAIR_A[0]] & ~c[:, PAIR_A[1]] & c[:, PAIR_B[0]] & c[:, PAIR_B[1]]
    b_swing = ~c[:, PAIR_B[0]] & ~c[:, PAIR_B[1]] & c[:, PAIR_A[0]] & c[:, PAIR_A[1]]
    return a_swing.astype(float) - b_swing.astype(float)


def gait_cycle(contact: np.ndarray, rate_hz: float = CONTROL_RATE_HZ) -> tuple[slice, float]:
    """The steady trot's whole gait cycles (first to last LF swing onset) and the gait frequency
    [Hz], one over the mean time between LF swing onsets; contact (T, 4)."""
    onsets = [a for a, _ in segments(contact[:, 0] < 0.5) if a > 0]
    if len(onsets) < 2:
        raise ValueError("need at least two LF swings to find the gait frequency")
    return slice(onsets[0], onsets[-1]), rate_hz / float(np.mean(np.diff(onsets)))


def fourier_at(values: np.ndarray, freq_hz: float, rate_hz: float = CONTROL_RATE_HZ) -> np.ndarray:
    """Each column's complex amplitude at ``freq_hz`` (mean removed): |c| the amplitude of its
    oscillation, angle(c) its phase; values (T,) or (T, n) sampled at ``rate_hz``."""
    x = np.asarray(values, dtype=float)
    t_s = np.arange(x.shape[0]) / rate_hz
    basis = np.exp(-2j * np.pi * freq_hz * t_s)
    if x.ndim == 1:
        return 2.0 * ((x - x.mean()) * basis).mean()
    return 2.0 * ((x - x.mean(axis=0)) * basis[:, None]).mean(axis=0)


def segments(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) runs of True in a boolean array."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    edges = np.flatnonzero(np.diff(m.astype(np.int8)))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


ACTIVE_VAR = 0.5  # a dim with a mean posterior variance below this is used by the encoder


def find_latent_dims(mu: np.ndarray, logvar: np.ndarray, contact: np.ndarray,
                     rate_hz: float = CONTROL_RATE_HZ, criterion: str = "contact") -> LatentInfo:
    """Drive / trot dims and the drive's offset, sign and amplitude (module docstring)."""
    posterior_var = np.exp(logvar).mean(axis=0)
    sign_t = swing_sign(contact)
    swing_corr = np.array([np.corrcoef(mu[:, j], sign_t)[0, 1] if mu[:, j].std() > 0 else 0.0
                           for j in range(mu.shape[1])])
    smallest_var = int(np.argmin(posterior_var))
    active = np.flatnonzero(posterior_var < ACTIVE_VAR)
    if criterion == "variance" or active.size == 0:
        drive = smallest_var
    elif criterion == "contact":
        drive = int(active[np.argmax(np.abs(swing_corr[active]))])
    else:
        raise ValueError(f"criterion must be 'contact' or 'variance', not {criterion!r}")
    steady, freq_hz = gait_cycle(contact, rate_hz)  # whole gait cycles of the steady trot
    coeff = fourier_at(mu[steady], freq_hz, rate_hz)
    amplitude = np.abs(coeff)
    lag = np.angle(coeff * np.conj(coeff[drive]))  # phase of each dim relative to d
    others = np.array([j for j in (active if active.size > 1 else range(mu.shape[1]))
                       if j != drive])
    if others.size:
        strong = others[amplitude[others] >= 0.25 * amplitude[others].max()]
        trot = int(strong[np.argmin(np.abs(np.abs(lag[strong]) - np.pi / 2))])
    else:
        trot = drive
    full_support = np.zeros(mu.shape[0], dtype=bool)
    full_support[steady] = (contact[steady] > 0.5).all(axis=1)
    if not full_support.any():
        full_support[steady] = sign_t[steady] == 0
    offset = float(mu[full_support, drive].mean())
    deviation = mu[:, drive] - offset
    sign = 1.0 if float((deviation * sign_t)[steady].sum()) >= 0.0 else -1.0
    peaks = [np.abs(deviation[a:b]).max() for a, b in segments(sign_t != 0) if b - a > 2]
    centre = mu[steady].mean(axis=0)
    z_nominal = centre.copy()
    # nominal window: the middle of a full support that follows a pair-B swing (the drive starts
    # with pair A), the one whose posterior mean is closest to z_nominal
    last_swing = np.zeros(mu.shape[0])
    current = 0.0
    for i, value in enumerate(sign_t):
        current = value if value != 0 else current
        last_swing[i] = current
    middles = [(a + b) // 2 for a, b in segments(full_support) if last_swing[a] < 0] or [
        (a + b) // 2 for a, b in segments(full_support)]
    candidates = np.array(middles)
    support_mean = mu[full_support].mean(axis=0)
    nominal_index = int(candidates[np.argmin(np.linalg.norm(mu[candidates] - support_mean,
                                                            axis=1))])
    z_nominal[drive] = offset
    return LatentInfo(
        drive_dim=drive, trot_dim=trot, drive_sign=sign, drive_offset=offset,
        drive_amplitude=float(np.mean(peaks)) if peaks else float(np.abs(deviation).max()),
        trot_amplitude=float(amplitude[trot]), trot_phase_rad=float(lag[trot]),
        gait_frequency_hz=float(freq_hz), z_nominal=[float(v) for v in z_nominal],
        posterior_var=[float(v) for v in posterior_var],
        mean_var=[float(v) for v in mu.var(axis=0)],
        method=f"drive: {criterion} criterion (shared.vae_latent); trot: active dim closest "
               "to pi/2 from the drive at the gait frequency",
        extra={"nominal_index": nominal_index, "smallest_variance_dim": smallest_var,
               "active_dims": [int(j) for j in active],
               "swing_corr": [float(v) for v in swing_corr],
               "amplitude_at_gait_freq": [float(v) for v in amplitude],
               "phase_rel_drive_rad": [float(v) for v in lag],
               "centre": [float(v) for v in centre],
               "full_support_mean": [float(v) for v in support_mean]},
    )


@torch.inference_mode()
def centre_offset(net: VaeNet, info: LatentInfo, span: float = 2.0,
                  points: int = 801) -> LatentInfo:
    """Offset moved to the centre of the predicted full-support band along z[d] (unchanged if
    the band around the data offset is missing or not flanked by both pairs' swings)."""
    device = next(net.parameters()).device
    values = np.linspace(-span, span, points) * info.drive_amplitude
    z = np.tile(np.asarray(info.z_nominal, dtype=np.float64), (points, 1))
    z[:, info.drive_dim] = info.drive_offset + info.drive_sign * values
    prob = torch.sigmoid(net.contact_logits(torch.as_tensor(z, dtype=torch.float32,
                                                            device=device)))[:, 0].cpu().numpy()
    full = (prob > 0.5).all(axis=1)
    sign = swing_sign(prob)
    centre = points // 2
    bands = [(a, b) for a, b in segments(full) if a <= centre < b] or segments(full)
    if not bands:
        return info
    a, b = min(bands, key=lambda ab: abs((ab[0] + ab[1]) / 2 - centre))
    if not (a > 0 and b < points and (sign[:a] < 0).any() and (sign[b:] > 0).any()):
        return info
    middle = 0.5 * (values[a] + values[b - 1])
    offset = info.drive_offset + info.drive_sign * middle
    extra = dict(info.extra, data_offset=info.drive_offset,
                 full_support_band=[float(values[a]), float(values[b - 1])])
    z_nominal = list(info.z_nominal)
    z_nominal[info.drive_dim] = float(offset)
    return dataclasses.replace(info, drive_offset=float(offset), z_nominal=z_nominal,
                               extra=extra)


@torch.inference_mode()
def predicted_phases(net: VaeNet, info: LatentInfo, values: np.ndarray) -> np.ndarray:
    """(len(values), 3) booleans at z[d] = offset + sign value, the other dims at z_nominal, the
    predictor's current tick: pair A in swing (both feet below 0.5), pair B in swing, all four
    feet in contact (full support)."""
    device = next(net.parameters()).device
    values = np.atleast_1d(np.asarray(values, dtype=np.float64))
    z = np.tile(np.asarray(info.z_nominal, dtype=np.float64), (values.size, 1))
    z[:, info.drive_dim] = info.drive_offset + info.drive_sign * values
    prob = torch.sigmoid(net.contact_logits(torch.as_tensor(z, dtype=torch.float32,
                                                            device=device)))[:, 0].cpu().numpy()
    lifted = prob < 0.5
    return np.stack([lifted[:, PAIR_A[0]] & lifted[:, PAIR_A[1]],
                     lifted[:, PAIR_B[0]] & lifted[:, PAIR_B[1]], ~lifted.any(axis=1)], axis=1)


SWING_A, SWING_B, FULL_SUPPORT = 0, 1, 2  # columns of predicted_phases


def _edge(net: VaeNet, info: LatentInfo, direction: float, column: int, inside: bool,
          grid: np.ndarray, tolerance: float) -> float | None:
    """Along v = direction * grid: the last value where ``column`` is ``not inside`` before it
    is ``inside`` up to the end of the grid (``inside`` True: where a swing starts for good),
    or the first value where it stops being ``inside`` (``inside`` False: where the band around
    0 ends), refined by bisection to ``tolerance``."""
    flags = predicted_phases(net, info, direction * grid)[:, column]
    if inside:
        if not flags[-1]:
            return None
        outside = np.flatnonzero(~flags)
        if outside.size == 0:
            return 0.0
        lo, hi = float(grid[outside[-1]]), float(grid[outside[-1] + 1])
    else:
        if not flags[0]:
            return 0.0
        out = np.flatnonzero(~flags)
        if out.size == 0:
            return None
        lo, hi = float(grid[out[0] - 1]), float(grid[out[0]])
    while hi - lo > tolerance:
        middle = 0.5 * (lo + hi)
        if predicted_phases(net, info, direction * middle)[0, column] == inside:
            hi = middle
        else:
            lo = middle
    return hi


def calibrate_drive(net: VaeNet, info: LatentInfo, span: float = 1.0, points: int = 2001,
                    tolerance: float = 1e-6) -> LatentInfo:
    """``info`` with the drive calibration (module docstring), searched on v in [0, span x the
    dataset amplitude]: the swing thresholds (from where on pair A / B is predicted in swing)
    and the full-support band edges (where the band of all four feet in contact around v = 0
    ends), and, in ``extra``, the swing fractions f_A, f_B of a sin^3 drive at the dataset
    amplitude. A missing swing leaves the checkpoint uncalibrated."""
    grid = np.linspace(0.0, span * info.drive_amplitude, points)
    swing_a = _edge(net, info, 1.0, SWING_A, True, grid, tolerance)
    swing_b = _edge(net, info, -1.0, SWING_B, True, grid, tolerance)
    edge_a = _edge(net, info, 1.0, FULL_SUPPORT, False, grid, tolerance)
    edge_b = _edge(net, info, -1.0, FULL_SUPPORT, False, grid, tolerance)
    out = dataclasses.replace(info, swing_threshold_a=swing_a, swing_threshold_b=swing_b,
                              support_edge_a=edge_a, support_edge_b=edge_b)
    calibration = out.drive_calibration()
    if calibration is not None:
        out.extra = dict(info.extra, swing_fraction_at_data_amplitude=[
            calibration.swing_fraction(p, info.drive_amplitude) for p in (0, 1)])
    return out
