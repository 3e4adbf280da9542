"""Where the closed loop leaves the expert's data: the encoder's 60 state features (standardised
with the checkpoint's statistics) of the VAE planner's closed loop against the expert's, at one
cadence and twist.

The expert side is the dataset's steadiest 4 s at the cadence (a whole command interval, its
ramp skipped, with the smallest commanded twist); the closed loop (lockstep, in-process, the
evaluation's :class:`vaeloco.evaluate.Run`) walks the same swing and twist. For each feature the
mean and the complex amplitude at the gait frequency, its phase referred to the robot's swings
(``swing_sign`` of the measured contacts), are compared: the features whose oscillation or mean
differ most are what the encoder sees that it never saw in training.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vaeloco.shared.clock import TICK_S
from vaeloco.shared.features import FEATURE_NAMES, FeatureStats
from vaeloco.shared.vae_latent import fourier_at, gait_cycle, swing_sign
from vaeloco.shared.vae_model import VaeModel

COMMAND_INTERVAL_TICKS = 2000  # the dataset's twist commands are resampled every 5 s
RAMP_TICKS = 300  # the operator's ramp to a new command, skipped
MEASURE_TICKS = 1600  # 4 s


@dataclass(frozen=True)
class GaitProfile:
    """One walk's features over its whole gait cycles: per feature the mean and the complex
    amplitude at the gait frequency (phase referred to the robot's swings), standardised units."""

    mean: np.ndarray  # (60,)
    oscillation: np.ndarray  # (60,) complex
    gait_frequency_hz: float
    in_air_fraction: float  # feet off the ground, mean over feet and ticks


def gait_profile(stats: FeatureStats, features: np.ndarray, contact: np.ndarray) -> GaitProfile:
    """The profile of raw features (T, 60) with measured contacts (T, 4), both at 400 Hz,
    standardised with a checkpoint's ``stats``."""
    steady, freq_hz = gait_cycle(contact)
    x = stats.standardise(features)[steady]
    reference = fourier_at(swing_sign(contact[steady]), freq_hz)
    if abs(reference) == 0.0:
        raise ValueError("no trot in these contacts: the swings have no component at the gait "
                         "frequency")
    oscillation = fourier_at(x, freq_hz) * np.conj(reference) / abs(reference)
    return GaitProfile(mean=x.mean(axis=0), oscillation=oscillation, gait_frequency_hz=freq_hz,
                       in_air_fraction=float(np.mean(contact[steady] < 0.5)))


def steadiest_expert_segment(model: VaeModel, data: Path, swing_s: float
                             ) -> tuple[str, np.ndarray, np.ndarray, np.ndarray]:
    """(episode, features, contact, mean commanded twist) of the dataset's 4 s at ``swing_s``
    with the smallest commanded twist."""
    from vaeloco.train import episode_paths, load_episode

    contact_target = model.card.get("data", {}).get("contact_target", "measured")
    best: tuple[float, str, np.ndarray, np.ndarray, np.ndarray] | None = None
    for path in episode_paths(data):
        with np.load(path) as arrays:
            if abs(float(np.median(arrays["gait"][:, 0])) - swing_s) > 1e-3:
                continue
        episode = load_episode(path, model.anchor, contact_target)
        if episode is None:
            continue
        for start in range(COMMAND_INTERVAL_TICKS + RAMP_TICKS,
                           episode.features.shape[0] - MEASURE_TICKS, COMMAND_INTERVAL_TICKS):
            cut = slice(start, start + MEASURE_TICKS)
            twist = episode.action[cut].mean(axis=0)
            size = float(np.abs(twist).sum())
            if best is None or size < best[0]:
                best = (size, path.stem, episode.features[cut], episode.contact[cut], twist)
    if best is None:
        raise ValueError(f"no episode of {data} walks at swing {swing_s} s")
    return best[1:]


def closed_loop_segment(model_path: Path, recipe: str, cadence_map: bool, swing_s: float,
                        stance_s: float | None, twist: np.ndarray, settle_s: float = 2.0
                        ) -> tuple[np.ndarray, np.ndarray]:
    """(features, contact) of the VAE planner's closed loop walking ``swing_s`` and ``twist``
    (vx, vy, wz) for 4 s after ``settle_s``: the rows the planner's own encoder saw."""
    from vaeloco.evaluate import EvaluationConfig, Run

    run = Run(model_path, EvaluationConfig(recipe=recipe, cadence_map=cadence_map))
    request = {"swing_s": swing_s, "vx": float(twist[0]), "vy": float(twist[1]),
               "wz": float(twist[2])}
    if stance_s is not None:
        request["stance_s"] = stance_s
    run.loop.request(**request)
    run.advance(settle_s)
    rows, contacts = [], []
    for _ in range(MEASURE_TICKS):
        run.advance(TICK_S)
        rows.append(run.loop.planner.features.latest()[0].copy())
        contacts.append(np.asarray(run.loop.state.contact, dtype=float))
    if run.fell is not None:
        raise RuntimeError(f"the closed loop fell: {run.fell}")
    return np.array(rows), np.array(contacts)


def compare(expert: GaitProfile, closed: GaitProfile, top: int = 10) -> dict[str, Any]:
    """The features whose oscillation and whose mean differ most, and the RMS over all."""
    gap = np.abs(closed.oscillation - expert.oscillation)
    shift = closed.mean - expert.mean

    def row(i: int) -> dict[str, Any]:
        return {"feature": FEATURE_NAMES[i],
                "amplitude_expert": float(abs(expert.oscillation[i])),
                "amplitude_closed_loop": float(abs(closed.oscillation[i])),
                "phase_expert_deg": math.degrees(float(np.angle(expert.oscillation[i]))),
                "phase_closed_loop_deg": math.degrees(float(np.angle(closed.oscillation[i]))),
                "mean_expert": float(expert.mean[i]), "mean_closed_loop": float(closed.mean[i])}

    return {"gait_frequency_hz": {"expert": expert.gait_frequency_hz,
                                  "closed_loop": closed.gait_frequency_hz},
            "in_air_fraction": {"expert": expert.in_air_fraction,
                                "closed_loop": closed.in_air_fraction},
            "oscillation_gap_rms": float(np.sqrt(np.mean(gap ** 2))),
            "mean_gap_rms": float(np.sqrt(np.mean(shift ** 2))),
            "largest_oscillation_gaps": [row(int(i)) for i in np.argsort(-gap)[:top]],
            "largest_mean_gaps": [row(int(i)) for i in np.argsort(-np.abs(shift))[:top]]}


def markdown(result: dict[str, Any]) -> str:
    """The comparison as text (what BENCHMARKS.md quotes)."""
    f, air = result["gait_frequency_hz"], result["in_air_fraction"]
    lines = [f"Closed loop against the expert ({result['episode']}, twist "
             f"{', '.join(f'{v:+.2f}' for v in result['twist'])}) at swing "
             f"{result['swing_s']:g} s: gait {f['expert']:.3f} → {f['closed_loop']:.3f} Hz, feet "
             f"in the air {air['expert']:.3f} → {air['closed_loop']:.3f}; RMS over the 60 "
             f"features: oscillation {result['oscillation_gap_rms']:.2f}, mean "
             f"{result['mean_gap_rms']:.2f} (standardised units).", "",
             "| feature | amplitude expert → closed loop | phase to the swings [°] | mean |",
             "|---|---|---|---|"]
    for r in result["largest_oscillation_gaps"]:
        lines.append(f"| {r['feature']} | {r['amplitude_expert']:.2f} → "
                     f"{r['amplitude_closed_loop']:.2f} | {r['phase_expert_deg']:.0f} → "
                     f"{r['phase_closed_loop_deg']:.0f} | {r['mean_expert']:+.2f} → "
                     f"{r['mean_closed_loop']:+.2f} |")
    return "\n".join(lines) + "\n"


def feature_gap(model_path: Path, data: Path, swing_s: float, recipe: str, cadence_map: bool,
                stance_s: float | None = None) -> dict[str, Any]:
    """Compare the closed loop with the expert's data at ``swing_s`` (module docstring)."""
    from vaeloco.shared.vae_model import load_model

    model = load_model(model_path, num_threads=1)
    episode, expert_features, expert_contact, twist = steadiest_expert_segment(model, data,
                                                                               swing_s)
    features, contact = closed_loop_segment(model_path, recipe, cadence_map, swing_s, stance_s,
                                            twist)
    result = compare(gait_profile(model.stats, expert_features, expert_contact),
                     gait_profile(model.stats, features, contact))
    return {"model": str(model_path), "data": str(data), "swing_s": swing_s,
            "stance_s": stance_s, "recipe": recipe, "cadence_map": cadence_map,
            "episode": episode, "twist": [float(v) for v in twist], **result}
