"""Online ranges measured in the sim (paper §V-D): full support, step height and step length
against their commands, the VAE planner walking (lockstep, in process, the quadrature recipe).

Each point is a fresh run: a warm-up trot at the dataset's gait, then the request (at the paper's
nominal swing of 312.5 ms), a settling time, and a measured window. Measured from the robot's
states: full-support durations (all four feet in contact), the apex clearance of each swing (the
foot sphere's lowest point above the ground) and the step length (forward travel of a foot
between lift-off and touchdown, base frame of the lift-off).
The paper: full support from 325 ms down to 19.4 ms, step height follows the drive amplitude,
step length the commanded velocity.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from vaeloco import gait_metrics  # noqa: E402
from vaeloco.evaluate import DATASET_GAIT  # noqa: E402
from vaeloco.loops import vae_loop  # noqa: E402
from vaeloco.paper.results import write_results  # noqa: E402
from vaeloco.shared.clock import TICK_S, ticks_in  # noqa: E402
from vaeloco.shared.episodes import Episode, EpisodeRecorder  # noqa: E402
from vaeloco.shared.geometry import feet_world, rotation_matrix_from_quat_wxyz, yaw_of  # noqa: E402
from vaeloco.shared.model_paths import DEFAULT_MODEL, path_for_results  # noqa: E402
from vaeloco.shared.robots import get_robot  # noqa: E402

PAPER = {"full_support_ms": [19.4, 325.0], "swing_ms": [125.0, 312.5]}
NOMINAL_SWING_S = 0.3125  # the paper's nominal cadence (§V-D)


@dataclass(frozen=True)
class Sweeps:
    stance_s: tuple[float, ...] = (0.0, 0.1, 0.2, 0.3, 0.4)
    amplitude_scale: tuple[float, ...] = (0.5, 0.75, 1.0, 1.25, 1.5)  # × the model's own
    vx_mps: tuple[float, ...] = (0.0, 0.1, 0.2, 0.3)
    warmup_s: float = 2.0
    settle_s: float = 3.5  # the operator ramps stance and amplitude more slowly than swing
    measure_s: float = 5.0

    @classmethod
    def quick(cls) -> Sweeps:
        return cls(stance_s=(0.0, 0.3), amplitude_scale=(1.5,), vx_mps=(0.3,),
                   warmup_s=1.0, settle_s=2.5, measure_s=2.5)


def walk(request: dict[str, float], sweeps: Sweeps, model_path: Path,
         robot: str = "anymal_b") -> tuple[Episode, float]:
    """The measured window of one fresh run after ``request``; and the model's amplitude."""
    loop = vae_loop(robot, model_path)
    amplitude = float(loop.planner.latent.drive_amplitude)
    loop.request(amplitude=amplitude, **DATASET_GAIT)
    recorder = EpisodeRecorder()
    fell = None
    for _ in range(ticks_in(sweeps.warmup_s)):
        fell = fell or loop.step().fell
    loop.request(**{"swing_s": NOMINAL_SWING_S, **request})
    for i in range(ticks_in(sweeps.settle_s + sweeps.measure_s)):
        tick = loop.step()
        fell = fell or tick.fell
        if fell:
            break
        if i >= ticks_in(sweeps.settle_s):
            recorder.add(tick.next_state)
    return recorder.episode(request=request, fell=fell), amplitude


def step_lengths_m(episode: Episode) -> np.ndarray:
    """Forward travel [m] of each foot from lift-off to touchdown, in the lift-off heading."""
    feet = feet_world(episode["base_pos_world"], episode["base_quat_world"],
                      episode["foot_pos_base"])
    rotations = rotation_matrix_from_quat_wxyz(episode["base_quat_world"])
    out = []
    for leg, a, b in gait_metrics.swing_runs(episode["contact"]):
        if (b - a) * TICK_S < 0.05 or a == 0 or b >= len(feet):
            continue
        yaw = yaw_of(rotations[a])
        travel = feet[b, leg, 0:2] - feet[a - 1, leg, 0:2]
        out.append(travel[0] * np.cos(yaw) + travel[1] * np.sin(yaw))
    return np.asarray(out)


def _median(values: np.ndarray) -> float | None:
    return float(np.median(values)) if values.size else None


def measure(episode: Episode, robot: str) -> dict[str, Any]:
    contact = episode["contact"] if episode.ticks else np.zeros((0, 4))
    if episode.ticks == 0:
        return {"fell": episode.meta["fell"], "full_support_s": None, "apex_m": None,
                "step_length_m": None, "swing_s": None}
    feet = feet_world(episode["base_pos_world"], episode["base_quat_world"],
                      episode["foot_pos_base"])
    return {"fell": episode.meta["fell"],
            "full_support_s": _median(gait_metrics.full_stance_durations_s(contact, TICK_S)),
            "apex_m": _median(gait_metrics.apex_clearances_m(
                feet[:, :, 2], contact, get_robot(robot).foot_radius_m, TICK_S)),
            "step_length_m": _median(step_lengths_m(episode)),
            "swing_s": _median(gait_metrics.swing_durations_s(contact, TICK_S))}


def online_ranges(sweeps: Sweeps, model_path: Path = DEFAULT_MODEL,
                  robot: str = "anymal_b") -> dict[str, Any]:
    points: list[tuple[str, float, dict[str, float]]] = (
        [("stance_s", s, {"stance_s": s}) for s in sweeps.stance_s]
        + [("amplitude_scale", a, {}) for a in sweeps.amplitude_scale]
        + [("vx_mps", v, {"vx": v}) for v in sweeps.vx_mps])
    result: dict[str, Any] = {"paper": PAPER, "nominal_swing_s": NOMINAL_SWING_S,
                              "model": path_for_results(model_path), "recipe": "quadrature",
                              "sweeps": {"stance_s": [], "amplitude_scale": [], "vx_mps": []}}
    amplitude = None
    for sweep, value, request in tqdm(points, desc="online ranges", unit="run"):
        if sweep == "amplitude_scale":
            if amplitude is None:  # the model's own amplitude, from a throwaway loop
                amplitude = float(vae_loop(robot, model_path).planner.latent.drive_amplitude)
            request = {"amplitude": value * amplitude}
        episode, amplitude = walk(request, sweeps, model_path, robot)
        result["sweeps"][sweep].append({"command": value, **measure(episode, robot)})
    result["amplitude"] = amplitude
    return result


def plot(result: dict[str, Any], path: Path) -> None:
    panels = (("stance_s", "full_support_s", "commanded stance_s [s]", "full support [s]"),
              ("amplitude_scale", "apex_m", "drive amplitude (× the model's)", "apex [m]"),
              ("vx_mps", "step_length_m", "commanded vx [m/s]", "step length [m]"))
    fig, axes = plt.subplots(1, 3, figsize=(14, 4), constrained_layout=True)
    for ax, (sweep, key, xlabel, ylabel) in zip(axes, panels, strict=True):
        rows = result["sweeps"][sweep]
        x = [r["command"] for r in rows if r[key] is not None]
        y = [r[key] for r in rows if r[key] is not None]
        ax.plot(x, y, "o-", color="black")
        if sweep == "stance_s":
            ax.plot(x, x, "--", color="tab:blue", label="ideal")
            ax.axhline(0.0194, color="tab:red", linewidth=0.8, label="paper's floor 19.4 ms")
            ax.legend()
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    fig.suptitle(f"VAE planner at swing {result['nominal_swing_s']} s")
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write(result: dict[str, Any], out_dir: Path) -> Path:
    return write_results(out_dir, "online_ranges", result, plot)
