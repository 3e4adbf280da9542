"""Sim cost per 2.5 ms control tick and lockstep real-time factor, for each robot, on one core.

    python -m bench.sim [--seconds 20]
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

from bench.common import percentiles_ms, pin_to_one_core, save
from vaeloco.services.sim.core import SimConfig, SimCore
from vaeloco.shared.clock import ticks_in
from vaeloco.shared.messages import JointCommand, encode
from vaeloco.shared.robots import ROBOT_NAMES


def bench_robot(robot: str, seconds: float) -> dict:
    core = SimCore(SimConfig(robot=robot))
    ticks = ticks_in(seconds)
    tick_s, encode_s = np.empty(ticks), np.empty(ticks)
    q_stand = core.backend.q_stand
    wall0 = time.perf_counter()
    for k in range(ticks):
        t0 = time.perf_counter()
        # What a lockstep tick costs the sim: take command k, step 5 substeps, measure, encode.
        core.accept_command(JointCommand(k=core.k, seq=k, tau_ff=np.zeros(12),
                                         q_ref=q_stand + 0.1 * np.sin(0.01 * k),
                                         qd_ref=np.zeros(12), kp=np.full(12, 200.0),
                                         kd=np.full(12, 5.0)))
        state, _ = core.step()
        t1 = time.perf_counter()
        encode(state)
        t2 = time.perf_counter()
        tick_s[k], encode_s[k] = t1 - t0, t2 - t1
    wall_s = time.perf_counter() - wall0
    model, data = core.backend.model, core.backend.data
    t0 = time.perf_counter()
    for _ in range(2000):
        mujoco.mj_step(model, data)
    step_us = (time.perf_counter() - t0) / 2000 * 1e6
    return {"tick": percentiles_ms(tick_s), "encode": percentiles_ms(encode_s),
            "physics_step_us": step_us, "physics_dt_s": model.opt.timestep,
            "substeps_per_tick": core.backend.substeps,
            "real_time_factor": seconds / wall_s}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per robot")
    args = parser.parse_args()
    pin_to_one_core()
    results = {robot: bench_robot(robot, args.seconds) for robot in ROBOT_NAMES}
    print(f"{'robot':<10} {'tick p50':>9} {'p99':>7} {'max':>7} ms  {'mj_step':>8} µs  "
          f"{'RTF':>6}")
    for robot, r in results.items():
        t = r["tick"]
        print(f"{robot:<10} {t['p50_ms']:>9.3f} {t['p99_ms']:>7.3f} {t['max_ms']:>7.3f}     "
              f"{r['physics_step_us']:>8.1f}     {r['real_time_factor']:>6.1f}")
    save("sim", results)


if __name__ == "__main__":
    main()
