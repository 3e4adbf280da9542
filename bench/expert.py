"""The expert: dataset generation speed (simulated seconds per wall second per worker) and the
planner's cost per 2.5 ms tick (p50 / p99), next to the WBC's and the sim's, on one core; the
planner also with its base motion re-solved every tick (``base_replan_ticks=1``, as before the
re-solve became event-driven), in the same run, for a like-for-like comparison.

    python -m bench.expert [--seconds 20] [--dataset-minutes 0.5]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.common import percentiles_ms, pin_to_one_core, save
from vaeloco.dataset import generate_dataset, sample_command
from vaeloco.loops import expert_loop
from vaeloco.services.planner.expert import ExpertPlannerConfig
from vaeloco.shared.clock import ticks_in
from vaeloco.shared.robots import ROBOT_NAMES


def bench_loop(robot: str, seconds: float, seed: int = 0,
               planner_config: ExpertPlannerConfig | None = None) -> dict:
    """Walk with a twist resampled every 5 s; per-tick wall time of each part of the loop, and
    its CPU time (the thread's; what a busy machine's preemption does not inflate)."""
    loop = expert_loop(robot, seed=seed, planner_config=planner_config)
    rng = np.random.default_rng(seed)
    command = np.zeros(3)
    wall = {part: [] for part in ("planner", "wbc", "sim")}
    cpu = {part: [] for part in ("planner", "wbc", "sim")}
    for k in range(ticks_in(seconds)):
        if k % 2000 == 0:
            command = sample_command(rng)
        state = loop.state
        w0, c0 = time.perf_counter(), time.thread_time()
        plan = loop.planner.plan(state, loop.planner.config.gait(*command))
        w1, c1 = time.perf_counter(), time.thread_time()
        out = loop.wbc.step(state, plan)
        w2, c2 = time.perf_counter(), time.thread_time()
        loop.sim.accept_command(out.command)
        loop.state, _ = loop.sim.step()
        w3, c3 = time.perf_counter(), time.thread_time()
        for part, (wa, wb, ca, cb) in (("planner", (w0, w1, c0, c1)), ("wbc", (w1, w2, c1, c2)),
                                       ("sim", (w2, w3, c2, c3))):
            wall[part].append(wb - wa)
            cpu[part].append(cb - ca)
    total_s = np.sum([wall[part] for part in wall], axis=0)
    out_ = {part: percentiles_ms(wall[part]) for part in wall}
    out_.update({f"{part}_cpu": percentiles_ms(cpu[part]) for part in cpu})
    out_["tick_total"] = percentiles_ms(total_s)
    out_["base_solves_per_tick"] = loop.planner.base_solves / len(total_s)
    out_["constrained_base_solves_per_tick"] = (loop.planner.base_planner.constrained_solves
                                                / len(total_s))
    return out_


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
    every_tick = ExpertPlannerConfig(base_replan_ticks=1)
    results = {"per_tick": {robot: bench_loop(robot, args.seconds) for robot in ROBOT_NAMES},
               "per_tick_base_every_tick": {robot: bench_loop(robot, args.seconds,
                                                              planner_config=every_tick)
                                            for robot in ROBOT_NAMES},
               "dataset_anymal_b": bench_dataset("anymal_b", args.dataset_minutes)}
    print(f"{'robot':<10} {'part':<26} {'p50':>7} {'p99':>7} {'max':>7} ms")
    for robot in ROBOT_NAMES:
        for label, key, parts in (("", "per_tick", ("planner", "planner_cpu", "wbc", "sim",
                                                 "tick_total")),
                                  (" (base every tick)", "per_tick_base_every_tick",
                                   ("planner", "planner_cpu"))):
            for part in parts:
                t = results[key][robot][part]
                print(f"{robot:<10} {part + label:<26} {t['p50_ms']:>7.3f} {t['p99_ms']:>7.3f} "
                      f"{t['max_ms']:>7.3f}")
    d = results["dataset_anymal_b"]
    print(f"dataset generation (anymal_b, {d['minutes']} min, 1 worker): "
          f"{d['sim_s_per_wall_s_per_worker']:.2f} sim-s per wall-s per worker")
    save("expert", results)


if __name__ == "__main__":
    main()
