"""The largest pushes the robot survives, standing and walking: what the sim's push limits are.

For each robot state (stand, trot in place at the nominal gait), horizontal direction (+x, -x,
+y, -y) and duration (a 0.1 s kick, a 2 s shove), and for a 2 s push down and up, the force is
bisected over [0, 500] N (the contract's bound): a force counts as survived if the robot survives
it at both gait phases (:mod:`vaeloco.push_trials`, in-process lockstep, the whole walking system
of ``vaeloco up``). The limits follow: the horizontal force limit is the weakest 0.1 s kick, the
impulse limit the weakest force × duration over both durations, the vertical limits the weakest
2 s push; each rounded down to 10 N (1 N s).

    python -m bench.push_limits [--robot anymal_b] [--steps 4] [--workers 2]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import multiprocessing as mp
import time

from bench.common import save
from vaeloco.push_trials import ROBOT_STATES, PushTrial, run_push_trial
from vaeloco.services.sim.push_limits import PushLimits
from vaeloco.shared.messages import MAX_PUSH_FORCE_N

HORIZONTAL = {"+x": (1.0, 0.0, 0.0), "-x": (-1.0, 0.0, 0.0), "+y": (0.0, 1.0, 0.0),
              "-y": (0.0, -1.0, 0.0)}
VERTICAL = {"down": (0.0, 0.0, -1.0), "up": (0.0, 0.0, 1.0)}
KICK_S, SHOVE_S = 0.1, 2.0


def largest_survived(args: tuple[str, str, tuple[float, float, float], float, str, int]) -> dict:
    """Bisect the force of one series; the largest force survived at both phases [N]."""
    robot, robot_state, direction, duration_s, name, steps = args
    low, high = 0.0, MAX_PUSH_FORCE_N
    probes = []
    for _ in range(steps):
        force = 0.5 * (low + high)
        outcomes = [run_push_trial(PushTrial(tuple(force * d for d in direction), duration_s,
                                             robot_state, phase, robot))
                    for phase in (0, 1)]
        survived = all(o.survived for o in outcomes)
        probes.append({"force_n": force, "survived": survived,
                       "fell": [o.fell for o in outcomes],
                       "lowest_base_m": min(o.lowest_base_m for o in outcomes)})
        low, high = (force, high) if survived else (low, force)
    return {"robot_state": robot_state, "direction": name, "duration_s": duration_s,
            "largest_survived_n": low, "first_fall_n": high if high < MAX_PUSH_FORCE_N else None,
            "probes": probes}


def limits_from(series: list[dict], robot: str) -> PushLimits:
    def floor(value: float, step: float) -> float:
        return step * math.floor(value / step)

    horizontal = [s for s in series if s["direction"] in HORIZONTAL]
    kicks = [s["largest_survived_n"] for s in horizontal if s["duration_s"] == KICK_S]
    impulses = [s["largest_survived_n"] * s["duration_s"] for s in horizontal]
    down = [s["largest_survived_n"] for s in series if s["direction"] == "down"]
    up = [s["largest_survived_n"] for s in series if s["direction"] == "up"]
    return PushLimits(horizontal_force_max_n=floor(min(kicks), 10.0),
                      horizontal_impulse_max_ns=floor(min(impulses), 1.0),
                      down_force_max_n=floor(min(down), 10.0), up_force_max_n=floor(min(up), 10.0),
                      source=f"python -m bench.push_limits --robot {robot}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="anymal_b")
    parser.add_argument("--steps", type=int, default=4, help="bisection steps per series")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    jobs = [(args.robot, state, d, t, name, args.steps) for state in ROBOT_STATES
            for name, d in HORIZONTAL.items() for t in (KICK_S, SHOVE_S)]
    jobs += [(args.robot, state, d, SHOVE_S, name, args.steps) for state in ROBOT_STATES
             for name, d in VERTICAL.items()]
    start = time.perf_counter()
    series = []
    with mp.get_context("spawn").Pool(args.workers) as pool:
        for result in pool.imap_unordered(largest_survived, jobs):
            series.append(result)
            print(f"{result['robot_state']:5s} {result['direction']:4s} "
                  f"{result['duration_s']:4.1f} s: survived {result['largest_survived_n']:5.1f} N"
                  f" (fell at {result['first_fall_n']})", flush=True)
    limits = limits_from(series, args.robot)
    print(f"limits: {limits}")
    save(f"push_limits_{args.robot}", {
        "wall_s": time.perf_counter() - start, "steps": args.steps,
        "series": sorted(series, key=lambda s: (s["robot_state"], s["direction"],
                                                s["duration_s"])),
        "limits": dataclasses.asdict(limits)})


if __name__ == "__main__":
    main()
