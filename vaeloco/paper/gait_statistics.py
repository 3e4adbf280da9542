"""ZMP and gait statistics of the VAE planner against the expert's dataset (paper §V-F, Figs. 9–10).

For the expert at the dataset's gait (what the dataset is made of) and for the VAE planner
walking in place at several cadences (lockstep, in process; stance 0.075 s as in the data, the
model's drive amplitude): the signed distance to the support line of the centroidal ZMP of the
*planned* motion (each tick's plan row, while exactly one diagonal pair is planned in contact;
``shared/zmp.py``) — the executed ZMP is the centre of pressure, on the line by physics — and the
measured swing and full-support durations.
The paper: the VAE planner's ZMP distribution is as close to the line as the dataset's, over a
range of its operating modes; swing 312.5 → 125 ms, full support down to 19.4 ms.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from vaeloco import gait_metrics  # noqa: E402
from vaeloco.loops import vae_loop  # noqa: E402
from vaeloco.paper.results import write_results  # noqa: E402
from vaeloco.paper.walks import PLAN_FIELDS, plan_row_extras  # noqa: E402
from vaeloco.shared import zmp  # noqa: E402
from vaeloco.shared.clock import CONTROL_RATE_HZ, TICK_S, ticks_in  # noqa: E402
from vaeloco.shared.episodes import Episode, EpisodeRecorder  # noqa: E402
from vaeloco.shared.model_paths import DEFAULT_MODEL, path_for_results  # noqa: E402
from vaeloco.shared.robots import get_robot  # noqa: E402

PAPER = {"swing_range_ms": [125.0, 312.5], "full_support_min_ms": 19.4,
         "zmp": "the VAE planner's distribution matches the dataset's (Fig. 9)"}
DEFAULT_SWINGS_S = (0.5, 0.3125, 0.25, 0.15)  # the dataset's cadence, then the paper's
WARM_UP_S = 3.0


def vae_walk(swing_s: float, seconds: float, model_path: Path = DEFAULT_MODEL,
             robot: str = "anymal_b") -> Episode:
    """The VAE planner trotting in place at ``swing_s`` for ``seconds`` after a warm-up: its
    measured states and its plans' first rows (``plan_*``)."""
    loop = vae_loop(robot, model_path)
    amplitude = loop.planner.latent.drive_amplitude
    loop.request(swing_s=swing_s, stance_s=0.075, amplitude=amplitude)
    recorder = EpisodeRecorder()
    for i in range(ticks_in(WARM_UP_S + seconds)):
        tick = loop.step()
        if tick.fell:
            break
        if i >= ticks_in(WARM_UP_S):
            recorder.add(tick.state, **plan_row_extras(tick.plan))
    return recorder.episode(robot=robot, swing_s=swing_s, fell=tick.fell)


def zmp_distances_m(episode: Episode, robot: str) -> np.ndarray:
    """Signed distances [m] of the planned motion's centroidal ZMP to the planned support line
    (planned two-foot stance), from the plan rows ``plan_*`` of the episode."""
    plan = {name: episode[f"plan_{name}"] for name in PLAN_FIELDS}
    point = zmp.zmp_from_trajectory(get_robot(robot), plan["base_pos_world"],
                                    plan["base_quat_world"], plan["base_twist_base"],
                                    plan["q"], plan["qd"], CONTROL_RATE_HZ)
    distances = zmp.support_line_distances(point, plan["foot_pos_world"], plan["contact"],
                                           plan["base_quat_world"])
    return distances[np.isfinite(distances)]


def _summary(values: np.ndarray) -> dict[str, float | int]:
    if values.size == 0:
        return {"n": 0}
    p = np.percentile(values, [5, 25, 50, 75, 95])
    return {"n": int(values.size), "p5": float(p[0]), "p25": float(p[1]), "median": float(p[2]),
            "p75": float(p[3]), "p95": float(p[4])}


def statistics(episode: Episode, robot: str) -> dict[str, Any]:
    contact = episode["contact"]
    return {"zmp_distance_m": _summary(zmp_distances_m(episode, robot)),
            "swing_s": _summary(gait_metrics.swing_durations_s(contact, TICK_S)),
            "full_support_s": _summary(gait_metrics.full_stance_durations_s(contact, TICK_S)),
            "_raw": {"zmp": zmp_distances_m(episode, robot).tolist(),
                     "swing": gait_metrics.swing_durations_s(contact, TICK_S).tolist(),
                     "full": gait_metrics.full_stance_durations_s(contact, TICK_S).tolist()}}


def gait_statistics(dataset: list[Episode], robot: str, swings_s: tuple[float, ...],
                    seconds: float, model_path: Path = DEFAULT_MODEL) -> dict[str, Any]:
    """Statistics of the dataset (pooled) and of the VAE planner at each commanded swing."""
    pooled: dict[str, list[float]] = {"zmp": [], "swing": [], "full": []}
    for episode in dataset:
        raw = statistics(episode, robot)["_raw"]
        for name in pooled:
            pooled[name] += raw[name]
    runs: dict[str, Any] = {"dataset": {
        "zmp_distance_m": _summary(np.asarray(pooled["zmp"])),
        "swing_s": _summary(np.asarray(pooled["swing"])),
        "full_support_s": _summary(np.asarray(pooled["full"])),
        "_raw": pooled, "episodes": len(dataset)}}
    for swing_s in tqdm(swings_s, desc="VAE walks", unit="cadence"):
        episode = vae_walk(swing_s, seconds, model_path, robot)
        runs[f"vae_swing_{swing_s:g}"] = {**statistics(episode, robot),
                                          "commanded_swing_s": swing_s,
                                          "fell": episode.meta.get("fell")}
    return {"paper": PAPER, "seconds_per_cadence": seconds, "model": path_for_results(model_path),
            "recipe": "quadrature", "runs": runs}


def dataset_card_zmp(data: Path) -> dict[str, Any]:
    """The planned-ZMP distances [m] the dataset generator measured over a whole dataset."""
    card = json.loads((Path(data) / "dataset.json").read_text())
    return card["zmp_support_line_distance_m"]["planned_centroidal"]


def plot(result: dict[str, Any], path: Path) -> None:
    names = list(result["runs"])
    labels = ["dataset" if n == "dataset" else f"VAE {result['runs'][n]['commanded_swing_s']:g} s"
              for n in names]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), constrained_layout=True)
    panels = (("zmp", 1e3, "ZMP to support line [mm]"), ("swing", 1e3, "swing [ms]"),
              ("full", 1e3, "full support [ms]"))
    for ax, (key, scale, title) in zip(axes, panels, strict=True):
        data = [np.asarray(result["runs"][n]["_raw"][key]) * scale for n in names]
        ax.boxplot([d if d.size else [np.nan] for d in data], showfliers=False)
        ax.set_xticks(range(1, len(names) + 1), labels, rotation=20)
        ax.set_title(title)
        ax.grid(alpha=0.3)
    axes[0].axhline(0.0, color="black", linewidth=0.6)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write(result: dict[str, Any], out_dir: Path) -> Path:
    return write_results(out_dir, "gait_statistics", result, plot, drop_from_runs="_raw")
