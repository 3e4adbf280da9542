"""The expert walks an experiment analyses: the dataset's episodes, or a short fresh one."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vaeloco.loops import default_gait, expert_loop
from vaeloco.shared.clock import ticks_in
from vaeloco.shared.episodes import Episode, EpisodeRecorder
from vaeloco.shared.messages import Plan

PLAN_FIELDS = ("base_pos_world", "base_quat_world", "base_twist_base", "q", "qd",
               "foot_pos_world", "contact")


def plan_row_extras(plan: Plan) -> dict[str, np.ndarray]:
    """The first row of a plan (what the WBC tracks this tick) as episode extras ``plan_*``."""
    return {f"plan_{name}": np.asarray(getattr(plan, name))[0] for name in PLAN_FIELDS}


def expert_walk(robot: str = "anymal_b", seconds: float = 12.0, seed: int = 0) -> Episode:
    """The expert trotting in place at the dataset's gait (swing 0.5 s, stance 0.075 s, §IV-A)
    for ``seconds``: its measured states and its plans' first rows (``plan_*``) as an episode."""
    loop = expert_loop(robot, seed=seed)
    gait = default_gait("expert")
    recorder = EpisodeRecorder()
    for _ in range(ticks_in(seconds)):
        tick = loop.step(gait)
        recorder.add(tick.state, **plan_row_extras(tick.plan))
    return recorder.episode(robot=robot, source="expert walk", seconds=seconds)


def dataset_episodes(data: Path, limit: int) -> list[Episode]:
    """The first ``limit`` episodes of a dataset folder (``vaeloco dataset``)."""
    paths = sorted(Path(data).glob("episode_*.npz"))[:limit]
    if not paths:
        raise ValueError(f"{data}: no episode_*.npz (make one with `vaeloco dataset`)")
    return [Episode.load(p) for p in paths]


def quick_dataset(out: Path, seed: int = 0, minutes: float = 1.0) -> Path:
    """``minutes`` of expert trotting as two episodes in ``out``, made once: the data of the
    experiments' ``--quick`` paths."""
    from vaeloco.dataset import CARD_NAME, generate_dataset

    if not (out / CARD_NAME).exists():
        generate_dataset("anymal_b", minutes=minutes, workers=1, seed=seed, out=out,
                         episode_s=30.0 * minutes, progress=False)
    return out
