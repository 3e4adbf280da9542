"""The expert: dataset generation speed (simulated seconds per wall second per worker) and the
planner's cost per 2.5 ms tick (p50 / p99), next to the WBC's and the sim's, on one core.

    python -m bench.expert [--seconds 20] [--dataset-minutes 0.5]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from bench.common import percentiles_ms, pin_to_one_core, save
from services.planner.expert_loop import ExpertLoop
from shared.robots import ROBOT_NAMES
from vaeloco.dataset import generate_dataset, sample_command


def bench_loop(robot: str, seconds: float, seed: int = 0) -> dict:
    """Walk with a twist resampled every 5 s; per-tick cost of each part of the loop."""
    loop = ExpertLoop(robot, seed=seed, record_timing=True)
    rng = np.random.default_rng(seed)
    command = np.zeros(3)
    for k in range(round(seconds * 400)):
        if k % 2000 == 0:
            command = sample_command(rng)
        loop.step(loop.planner.config.gait(*command))
    timing = loop.timing
    planner_s = np.array(timing.planner_s)
    total_s = planner_s + np.array(timing.wbc_s) + np.array(timing.sim_s)
    return {"planner": percentiles_ms(planner_s), "wbc": percentiles_ms(timing.wbc_s),
            "sim": percentiles_ms(timing.sim_s), "tick_total": percentiles_ms(total_s),
            "base_solves_per_tick": loop.planner.base_solves / len(planner_s),
            "constrained_base_solves_per_tick":
                loop.planner.base_planner.constrained_solves / len(planner_s)}


def bench_dataset(robot: str, minutes: float) -> dict:
    """Generate a small dataset with one worker (files in a temporary folder)."""
    with tempfile.TemporaryDirectory() as folder:
        card = generate_dataset(robot, minutes, 1, 0, Path(folder), episode_s=30.0,
                                progress=False)
    return {"minutes": minutes, **card["speed"], "episodes_kept": card["counts"]["episodes_kept"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0,
                        help="simulated seconds of walking per robot for the per-tick costs")
    parser.add_argument("--dataset-minutes", type=float, default=0.5,
                        help="minutes of ANYmal B dataset to generate for the speed")
    args = parser.parse_args()
    pin_to_one_core()
    results = {"per_tick": {robot: bench_loop(robot, args.seconds) for robot in ROBOT_NAMES},
               "dataset_anymal_b": bench_dataset("anymal_b", args.dataset_minutes)}
    print(f"{'robot':<10} {'part':<8} {'p50':>7} {'p99':>7} {'max':>7} ms")
    for robot, parts in results["per_tick"].items():
        for part in ("planner", "wbc", "sim", "tick_total"):
            t = parts[part]
            print(f"{robot:<10} {part:<8} {t['p50_ms']:>7.3f} {t['p99_ms']:>7.3f} "
                  f"{t['max_ms']:>7.3f}")
    d = results["dataset_anymal_b"]
    print(f"dataset generation (anymal_b, {d['minutes']} min, 1 worker): "
          f"{d['sim_s_per_wall_s_per_worker']:.2f} sim-s per wall-s per worker")
    save("expert", results)


if __name__ == "__main__":
    main()
