"""The encoder's trot dim against its drive dim on the expert's own data, at each of the
dataset's cadences: the open-loop yardstick of the closed-loop trot lag (`vaeloco evaluate`).

For each episode of a dataset the checkpoint encodes consecutive 400 Hz windows (as the planner
does), and the trot dim's phase relative to sign (z[d] - offset) is taken at the episode's gait
frequency, as drive / trot discovery does (``shared.vae_latent``) and as the evaluation's
"trot to encoder drive" column does in closed loop. Nothing is written: the expert walks, the
encoder only watches.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vaeloco.shared.features import encoder_windows
from vaeloco.shared.vae_latent import fourier_at, gait_cycle, posterior, swing_sign
from vaeloco.shared.vae_model import VaeModel
from vaeloco.train import episode_paths, load_episode, split_names


@dataclass(frozen=True)
class DataLagConfig:
    episodes_per_cadence: int = 2
    skip_s: float = 1.5  # the episode's first gait cycle is walked in place (dataset card)
    measure_s: float = 20.0


def episode_lag(model: VaeModel, features: np.ndarray, contact: np.ndarray,
                config: DataLagConfig = DataLagConfig()) -> dict[str, float]:
    """Trot-to-drive lag [deg], the gait frequency and both dims' amplitudes over one episode's
    steady trot (features raw, contact measured, both (T, ·) at 400 Hz)."""
    latent = model.latent
    if latent is None or latent.trot_dim is None:
        raise ValueError("the checkpoint has no drive / trot dimensions (`vaeloco model info`)")
    cfg = model.net.config
    history = (cfg.n_states - 1) * cfg.stride
    start = max(history, round(config.skip_s * 400))
    end = min(features.shape[0], start + round(config.measure_s * 400))
    if end - start < 800:
        raise ValueError(f"episode too short: {features.shape[0]} ticks")
    ks = np.arange(start, end)
    windows = encoder_windows(model.stats.standardise(features[:end]), ks, cfg.n_states,
                              cfg.stride)
    mu, _ = posterior(model.net, windows)
    steady, freq_hz = gait_cycle(contact[ks])
    drive = latent.drive_sign * (mu[steady, latent.drive_dim] - latent.drive_offset)
    c_drive = fourier_at(drive, freq_hz)
    c_trot = fourier_at(mu[steady, latent.trot_dim], freq_hz)
    c_robot = fourier_at(swing_sign(contact[ks][steady]), freq_hz)
    return {"gait_frequency_hz": freq_hz,
            "trot_to_drive_deg": math.degrees(np.angle(c_trot * np.conj(c_drive))),
            "drive_to_robot_swings_deg": math.degrees(np.angle(c_drive * np.conj(c_robot))),
            "drive_amplitude": float(abs(c_drive)), "trot_amplitude": float(abs(c_trot))}


def data_lags(model_path: Path, data: Path, config: DataLagConfig = DataLagConfig()
              ) -> dict[str, Any]:
    """:func:`episode_lag` of the checkpoint at ``model_path`` for the first
    ``episodes_per_cadence`` episodes of each commanded swing in ``data``, grouped by cadence
    (held-out episodes marked)."""
    from vaeloco.shared.vae_model import load_model

    model = load_model(model_path, num_threads=1)
    paths = episode_paths(data)
    _, held_out = split_names([p.stem for p in paths])
    contact_target = model.card.get("data", {}).get("contact_target", "measured")
    by_swing: dict[float, list[dict[str, Any]]] = {}
    for path in paths:
        with np.load(path) as arrays:  # the commanded swing first: only the episodes used load
            swing_s = float(np.median(arrays["gait"][:, 0]))
        rows = by_swing.setdefault(round(swing_s, 4), [])
        if len(rows) >= config.episodes_per_cadence:
            continue
        episode = load_episode(path, model.anchor, contact_target)
        if episode is None:
            continue
        row = episode_lag(model, episode.features, episode.contact, config)
        rows.append({"episode": path.stem, "held_out": path.stem in held_out, **row})
    cadences = []
    for swing_s in sorted(by_swing, reverse=True):
        rows = by_swing[swing_s]
        lags = np.array([r["trot_to_drive_deg"] for r in rows])
        mean_lag = math.degrees(np.angle(np.exp(1j * np.radians(lags)).mean()))
        cadences.append({"swing_s": swing_s, "trot_to_drive_deg": mean_lag,
                         "spread_deg": float(np.ptp(lags)), "episodes": rows})
    return {"model": str(model_path), "data": str(data), "config": asdict(config),
            "drive_dim": model.latent.drive_dim, "trot_dim": model.latent.trot_dim,
            "cadences": cadences}


def markdown(result: dict[str, Any]) -> str:
    """One line per cadence: what BENCHMARKS.md quotes."""
    lines = [f"Trot dim {result['trot_dim']} against drive dim {result['drive_dim']} on the "
             f"expert's data ({result['data']}):", "",
             "| swing [s] | gait [Hz] | trot to drive [°] | spread [°] | drive to robot's swings "
             "[°] | episodes |", "|---|---|---|---|---|---|"]
    for c in result["cadences"]:
        rows = c["episodes"]
        freq = np.mean([r["gait_frequency_hz"] for r in rows])
        robot = np.mean([r["drive_to_robot_swings_deg"] for r in rows])
        names = ", ".join(r["episode"] + (" (held out)" if r["held_out"] else "") for r in rows)
        lines.append(f"| {c['swing_s']:g} | {freq:.3f} | {c['trot_to_drive_deg']:.1f} | "
                     f"{c['spread_deg']:.1f} | {robot:.1f} | {names} |")
    return "\n".join(lines) + "\n"
