"""The cost of each service's core in one process, on ``bench.loop``'s walk: what the services'
CPU per tick is compared with (issue target: each control service ≤ 1.5× its core).

    python -m bench.loop_cores [--seconds 20] [--swing 0.25] [--robot anymal_b] [--paced]

The in-process twin of ``bench.loop --planner-mode vae --walk`` (:func:`vaeloco.loops.walk_loop`,
the same cores the services run): the VAE planner trots at 0.3 m/s with the given swing, the
monitor scores every state. Each tick the planner's plan (its encoder's observe included), the
WBC's step, the monitor's step, the sim's step and the operator's tick are timed with
``perf_counter``; pinned to one core, one BLAS/torch thread. Printed per core: ms per tick
(p50 / p99 / mean) and the mean as cores at 400 Hz.

By default the ticks run back to back. With ``--paced`` each tick starts at its own 400 Hz
deadline and the thread sleeps in between, as every service does in real time: the same work,
with the CPU idle between ticks. The thread's whole CPU time over the timed ticks
(``time.thread_time``, the sleeps' own cost included) is printed beside the cores' sum: what one
process doing all the work would cost in real time, with no message at all.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from bench.common import percentiles_ms, pin_to_one_core, save
from vaeloco.loops import WalkConfig, walk_loop
from vaeloco.shared.blas import set_blas_threads
from vaeloco.shared.clock import CONTROL_RATE_HZ, TICK_S, ticks_in

CORES = ("sim", "wbc", "planner", "monitor", "operator")
WARM_UP_S = 2.0  # the encoder window fills and the trot starts; not timed


def measure(robot: str, seconds: float, swing_s: float, paced: bool = False) -> dict:
    import torch

    torch.set_num_threads(1)
    set_blas_threads(1)
    loop = walk_loop(WalkConfig(robot=robot, planner="vae", swing_s=swing_s))
    loop.request(vx=0.3)
    times = {name: [] for name in CORES}
    lowest_m = np.inf
    warm_up_ticks = ticks_in(WARM_UP_S)
    late_ticks = 0
    cpu_start_s = wall_start_s = 0.0
    for tick in range(ticks_in(WARM_UP_S + seconds)):
        timed = tick >= warm_up_ticks
        if tick == warm_up_ticks:
            cpu_start_s, wall_start_s = time.thread_time(), time.perf_counter()
        if paced and timed:
            deadline_s = wall_start_s + (tick - warm_up_ticks) * TICK_S
            wait_s = deadline_s - time.perf_counter()
            if wait_s > 0.0:
                time.sleep(wait_s)
            else:
                late_ticks += 1
        state, t_s = loop.state, float(loop.state.t)
        t0 = time.perf_counter()
        loop.operator.tick(t_s, TICK_S)
        gait = loop.operator.gait
        t1 = time.perf_counter()
        plan = loop.planner.plan(state, gait)
        t2 = time.perf_counter()
        output = loop.wbc.step(state, plan)
        t3 = time.perf_counter()
        monitor = loop.monitor.step(state, gait)
        if monitor.override is not None:
            loop.operator.apply_override(monitor.override, t_s)
        t4 = time.perf_counter()
        loop.sim.accept_command(output.command)
        loop.state, _ = loop.sim.step()
        t5 = time.perf_counter()
        lowest_m = min(lowest_m, float(loop.state.base_pos_world[2]))
        if timed:
            for name, dt in zip(("operator", "planner", "wbc", "monitor", "sim"),
                                (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4), strict=True):
                times[name].append(dt)
    cpu_s, wall_s = time.thread_time() - cpu_start_s, time.perf_counter() - wall_start_s
    cores = {}
    for name, samples in times.items():
        samples_s = np.array(samples)
        cores[name] = {**percentiles_ms(samples_s),
                       "cores_at_400hz": float(samples_s.mean() * CONTROL_RATE_HZ)}
    timed_ticks = len(times["sim"])
    return {"robot": robot, "seconds": seconds, "swing_s": swing_s, "paced": paced,
            "cores": cores, "cores_total": sum(c["cores_at_400hz"] for c in cores.values()),
            "thread_cpu_ms_per_tick": 1e3 * cpu_s / timed_ticks,
            "thread_cpu_cores_at_400hz": cpu_s / timed_ticks * CONTROL_RATE_HZ,
            "wall_s": wall_s, "late_ticks": late_ticks, "min_base_height_m": lowest_m}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--swing", type=float, default=0.25)
    parser.add_argument("--robot", default="anymal_b")
    parser.add_argument("--paced", action="store_true",
                        help="start each tick at its 400 Hz deadline, sleeping in between")
    args = parser.parse_args()
    pin_to_one_core()
    result = measure(args.robot, args.seconds, args.swing, args.paced)
    pacing = "paced at 400 Hz" if args.paced else "back to back"
    print(f"{args.robot}, VAE walk 0.3 m/s, swing {args.swing:g} s, {args.seconds:g} s in one "
          f"process, {pacing} (lowest base {result['min_base_height_m']:.3f} m):")
    for name, c in result["cores"].items():
        print(f"  {name:9s} p50 {c['p50_ms']:.3f} / p99 {c['p99_ms']:.3f} / mean "
              f"{c['mean_ms']:.3f} ms per tick = {c['cores_at_400hz']:.3f} cores at 400 Hz")
    print(f"  total {result['cores_total']:.3f} cores at 400 Hz")
    print(f"  thread CPU {result['thread_cpu_ms_per_tick']:.3f} ms per tick = "
          f"{result['thread_cpu_cores_at_400hz']:.3f} cores at 400 Hz over {result['wall_s']:.1f} s"
          f" wall ({result['late_ticks']} ticks started late)")
    save(f"loop_cores_{args.robot}{'_paced' if args.paced else ''}", result)


if __name__ == "__main__":
    main()
