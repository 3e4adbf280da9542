"""Open-loop gait decoding (paper §III-A, Fig. 3): drive signal -> z[d] -> decoder.

Each tick the drive signal (``vaeloco.shared.drive_signal``) is written into the drive dimension,
z[d] = offset + sign * A sin^3(phi); the decoder's first row (the current state) gives that
tick's joint angles and the predictor's first row its feet-in-contact probabilities. The drive
signal uses the checkpoint's calibration (``LatentInfo.drive_calibration``: the phase rate and
hold that make the predicted swing last swing_s and the full support stance_s) when it has one;
``calibrated=False`` gives eqs. 7-9 as written. Modes:

- ``fixed`` (default): the other dims are the checkpoint's ``z_nominal`` (the centre of the
  held-out trot's latent orbit, ``shared.vae_latent``); no encoder in the loop: what the latent
  structure alone produces.
- ``drive_trot``: as ``fixed``, plus the trot signal written into the trot dim (paper §V-A: two
  injected oscillations, the second pi/2 out of phase, decode to trot with a step length).
- ``feedback``: the paper's planning loop (§III-B) with the decoder as the plant: a 400 Hz
  history starts from the checkpoint's nominal window, each tick is encoded, z[d] overwritten,
  the latent low-passed (Butterworth 10 Hz), decoded, and the decoded next state x_{k+1} appended
  to the history, so the other dims (the trot signal) are inferred rather than held.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from vaeloco.shared.clock import CONTROL_RATE_HZ
from vaeloco.shared.drive_signal import DriveSignal
from vaeloco.shared.features import FEATURE_SLICES, window_offsets
from vaeloco.shared.vae_filter import LatentLowPass
from vaeloco.shared.vae_latent import PAIR_A, PAIR_B, segments
from vaeloco.shared.vae_model import VaeModel, load_model


@dataclass
class DecodeResult:
    """Per tick: time, drive value and phase, latent, decoded q, contact probabilities."""

    t_s: np.ndarray  # (T,)
    drive: np.ndarray  # (T,) drive value A sin^3(phi) (before offset and sign)
    phase_rad: np.ndarray  # (T,) wrapped to [0, 2 pi)
    z: np.ndarray  # (T, latent)
    q_rad: np.ndarray  # (T, 12) decoded joint angles (first decoded row)
    states: np.ndarray  # (T, 60) first decoded row, feature units
    contact_prob: np.ndarray  # (T, 4) predicted feet in contact now
    swing_s: float
    stance_s: float
    amplitude: float


def drive_latents(model: VaeModel, swing_s: float, stance_s: float, amplitude: float,
                  ticks: int, trot: bool = False,
                  calibrated: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(z (T, latent), drive (T,), phase (T,)) with constant gait parameters; ``trot`` also
    writes the trot signal (§V-A: the second oscillation, pi/2 out of phase, sets the step
    length): z[t] = nominal + (A / A_data) (centre - nominal + sign A_t sin(phi + lag)), so that
    amplitude 0 stands on the nominal latent and the data's amplitude follows the data's orbit.
    ``calibrated``: the drive signal with the checkpoint's calibration (if it has one)."""
    info = model.latent
    if info is None:
        raise ValueError("checkpoint has no drive dimension (train it to the end first)")
    signal = DriveSignal(CONTROL_RATE_HZ, info.drive_calibration() if calibrated else None)
    drive = np.empty(ticks)
    phase = np.empty(ticks)
    for i in range(ticks):
        phase[i] = signal.phase_rad
        drive[i] = signal.step(swing_s, stance_s, amplitude)
    z = np.tile(np.asarray(info.z_nominal, dtype=np.float64), (ticks, 1))
    z[:, info.drive_dim] = info.drive_offset + info.drive_sign * drive
    if trot and info.trot_dim != info.drive_dim:
        scale = amplitude / info.drive_amplitude if info.drive_amplitude > 0 else 0.0
        nominal = info.z_nominal[info.trot_dim]
        centre = info.extra.get("centre", info.z_nominal)[info.trot_dim]
        z[:, info.trot_dim] = nominal + scale * (centre - nominal + info.drive_sign
                                                 * info.trot_amplitude
                                                 * np.sin(phase + info.trot_phase_rad))
    return z, drive, phase


@torch.inference_mode()
def decode_latents(model: VaeModel, z: np.ndarray, action: np.ndarray) -> tuple[np.ndarray,
                                                                              np.ndarray]:
    """First decoded row (T, 60, feature units) and current contact probabilities (T, 4)."""
    zt = torch.as_tensor(z, dtype=torch.float32)
    at = torch.as_tensor(np.broadcast_to(np.asarray(action, float), (len(z), 3)).copy(),
                         dtype=torch.float32)
    rows = model.net.decode(zt, at)[:, 0].numpy().astype(np.float64)
    prob = torch.sigmoid(model.net.contact_logits(zt))[:, 0].numpy().astype(np.float64)
    return model.unstandardise(rows), prob


def decode_feedback(model: VaeModel, drive_z: np.ndarray,
                    action: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``feedback`` mode: (z (T, latent), first rows (T, 60) feature units, contacts (T, 4))
    with z[d] forced to ``drive_z`` (T,)."""
    if model.nominal_window is None or model.latent is None:
        raise ValueError("checkpoint has no nominal window / drive dimension")
    cfg = model.config
    d = model.latent.drive_dim
    window = np.asarray(model.nominal_window, dtype=np.float64)
    history = np.empty((cfg.stride * (cfg.n_states - 1) + 1, cfg.state_dim))
    history[::cfg.stride] = window  # 400 Hz history: window rows, linear in between
    for i in range(1, cfg.stride):
        history[i::cfg.stride] = window[:-1] + (window[1:] - window[:-1]) * i / cfg.stride
    offsets = window_offsets(cfg.n_states, cfg.stride) + history.shape[0] - 1
    low_pass = LatentLowPass(cfg.latent)
    ticks = len(drive_z)
    zs, rows, prob = np.empty((ticks, cfg.latent)), np.empty((ticks, cfg.state_dim)), np.empty(
        (ticks, 4))
    for k in range(ticks):
        mu, _ = model.encode(history[offsets])
        z = mu.astype(np.float64)
        z[d] = drive_z[k]
        z = low_pass.step(z)
        decoded = model.decode(z, action).astype(np.float64)
        zs[k], rows[k], prob[k] = z, decoded[0], model.contacts(z)[0]
        history = np.roll(history, -1, axis=0)
        history[-1] = decoded[1]
    return zs, model.unstandardise(rows), prob


def decode_open_loop(model_path: Path, swing_s: float = 0.5, stance_s: float = 0.075,
                     amplitude: float | None = None, seconds: float = 4.0,
                     action: tuple[float, float, float] = (0.0, 0.0, 0.0),
                     plot: Path | None = None, mode: str = "fixed",
                     calibrated: bool = True) -> DecodeResult:
    """Decode ``seconds`` of drive signal; ``amplitude`` None = the dataset's (checkpoint's);
    ``mode`` "fixed", "drive_trot" or "feedback" (module docstring); ``calibrated`` False: the
    uncalibrated drive mapping (eqs. 7-9 as written)."""
    model = load_model(model_path)
    if model.latent is None:
        raise ValueError(f"{model_path} has no drive dimension")
    amp = model.latent.drive_amplitude if amplitude is None else float(amplitude)
    ticks = int(round(seconds * CONTROL_RATE_HZ))
    z, drive, phase = drive_latents(model, swing_s, stance_s, amp, ticks,
                                    trot=mode == "drive_trot", calibrated=calibrated)
    if mode in ("fixed", "drive_trot"):
        states, prob = decode_latents(model, z, action)
    elif mode == "feedback":
        z, states, prob = decode_feedback(model, z[:, model.latent.drive_dim],
                                          np.asarray(action, dtype=np.float64))
    else:
        raise ValueError(f"mode must be 'fixed', 'drive_trot' or 'feedback', not {mode!r}")
    result = DecodeResult(np.arange(ticks) / CONTROL_RATE_HZ, drive, phase, z,
                          states[:, FEATURE_SLICES["q"]], states, prob, swing_s, stance_s, amp)
    if plot is not None:
        plot_result(result, Path(plot), title=f"{Path(model_path).parent.name}: swing "
                    f"{swing_s:g} s, stance {stance_s:g} s, amplitude {amp:.3g}")
    return result


def contact_timing(contact_prob: np.ndarray, rate_hz: float = CONTROL_RATE_HZ,
                   threshold: float = 0.5) -> dict[str, object]:
    """Gait timing of predicted contacts (T, 4): the swings of each diagonal pair (both feet of
    the pair below ``threshold``), full support (all four above), the order of the swings, and
    the time from one pair's swing onset to the other's. Edge segments (cut by the ends) are
    dropped."""
    c = contact_prob >= threshold
    ticks = c.shape[0]

    def inner(runs: list[tuple[int, int]]) -> list[tuple[int, int]]:
        return [(a, b) for a, b in runs if a > 0 and b < ticks]

    swings = []
    for pair_id, (i, j) in enumerate((PAIR_A, PAIR_B)):
        mask = ~c[:, i] & ~c[:, j]
        swings += [(a, b, pair_id) for a, b in inner(segments(mask))]
    swings.sort()
    any_swing = ~c.all(axis=1)
    full = inner(segments(c.all(axis=1)))
    onsets = [a for a, _, _ in swings]
    order = [p for _, _, p in swings]
    odd_feet = ~c.all(axis=1) & ~(
        (~c[:, PAIR_A[0]] & ~c[:, PAIR_A[1]] & c[:, PAIR_B[0]] & c[:, PAIR_B[1]])
        | (~c[:, PAIR_B[0]] & ~c[:, PAIR_B[1]] & c[:, PAIR_A[0]] & c[:, PAIR_A[1]]))
    return {
        "swing_s": [(b - a) / rate_hz for a, b, _ in swings],
        "swing_pairs": order,
        "alternating": all(x != y for x, y in zip(order, order[1:], strict=False)),
        "full_support_s": [(b - a) / rate_hz for a, b in full],
        "onset_interval_s": list(np.diff(onsets) / rate_hz),
        "swing_fraction": float(any_swing.mean()),
        "non_diagonal_fraction": float(odd_feet.mean()),
    }


def plot_result(result: DecodeResult, path: Path, title: str = "") -> Path:
    """Drive signal, decoded joint angles (HAA, HFE, KFE) and the predicted gait diagram."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    legs = ("LF", "RF", "LH", "RH")
    fig, axes = plt.subplots(5, 1, figsize=(10, 11), sharex=True,
                             gridspec_kw={"height_ratios": [1, 1.3, 1.3, 1.3, 1]})
    t = result.t_s
    axes[0].plot(t, result.drive, color="tab:red")
    axes[0].set_ylabel("drive\nA sin³φ")
    for row, joint in enumerate(("HAA", "HFE", "KFE")):
        ax = axes[1 + row]
        for leg_i, leg in enumerate(legs):
            ax.plot(t, result.q_rad[:, 3 * leg_i + row], label=leg)
        ax.set_ylabel(f"q {joint} [rad]")
    axes[1].legend(ncol=4, fontsize=8, loc="upper right")
    ax = axes[4]
    stance = result.contact_prob >= 0.5
    for leg_i in range(len(legs)):
        runs = segments(stance[:, leg_i])
        ax.broken_barh([(t[a], (b - a) / CONTROL_RATE_HZ) for a, b in runs], (leg_i - 0.4, 0.8),
                       color="tab:blue" if leg_i in PAIR_A else "tab:orange")
    ax.set_yticks(range(4), legs)
    ax.invert_yaxis()
    ax.set_ylabel("stance")
    ax.set_xlabel("time [s]")
    if title:
        axes[0].set_title(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
