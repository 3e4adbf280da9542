"""The monitor: false alarms in nominal walking after calibration, the smallest detected push and
its detection latency, and the cost of one ELBO sample. In one process, lockstep (sim + planner +
WBC + operator + monitor cores), the threshold from ``monitor.json`` beside the model.

    python -m bench.monitor [--planner vae|expert] [--commands none|random]
                            [--nominal-minutes 2] [--forces 40,60,80,100,150] [--trials 3]
                            [--seed 1]

Nominal: walking the planner's nominal gait (VAE: swing 0.25 s) with a seed other than the
calibration's, in place (``--commands none``) or with the dataset's random twist commands
resampled every 5 s (``random``; the monitor then uses its moving threshold); every start event
is a false alarm. Sweep: lateral 0.1 s pushes while walking in place, pushed at ``trials`` gait
phases; a push counts as detected when the monitor's ``start`` event comes within 50 ms of the
push's onset in every trial.
"""

from __future__ import annotations

import argparse
import time

from bench.common import percentiles_ms, save
from vaeloco.calibrate import nominal_walk, summary
from vaeloco.experiment import push_trial
from vaeloco.loops import WalkConfig, walk_loop
from vaeloco.services.monitor.core import MonitorConfig, MonitorCore
from vaeloco.shared.model_paths import DEFAULT_MODEL


def bench_nominal(planner: str, minutes: float, seed: int, commands: str) -> dict:
    loop = walk_loop(WalkConfig(planner=planner, seed=seed, monitor=MonitorConfig(respond=False)))
    walk = nominal_walk(loop, 60.0 * minutes, seed, commands, progress=True,
                        desc="nominal walk")
    return {"planner": planner, "commands": commands, "minutes": minutes, "seed": seed,
            "threshold": loop.monitor.threshold, "threshold_source": loop.monitor.threshold_source,
            "fell": walk["fell"], "samples": int(walk["elbo"].size),
            "events": len([e for e in walk["events"] if e["kind"] == "start"]),
            "elbo": summary(walk["elbo"]) if walk["elbo"].size else None}


def bench_sweep(planner: str, forces: list[float], trials: int) -> dict:
    rows = []
    for force in forces:
        for trial in range(trials):
            row = push_trial(force, None, False, planner, push_at_s=3.0 + 0.15 * trial,
                             observe_s=0.5, seed=trial)
            rows.append({k: row[k] for k in ("force_n", "push_at_s", "detected",
                                             "detect_latency_ms", "detected_within_50ms",
                                             "pre_push_max_elbo", "post_push_max_elbo",
                                             "events_before_push", "threshold",
                                             "peak_lateral_velocity_mps", "survived")})
            print(f"  {force:6.1f} N at {row['push_at_s']:.2f} s: detected {row['detected']} "
                  f"latency {row['detect_latency_ms']} ms, peak ELBO "
                  f"{row['post_push_max_elbo']:.1f} (threshold {row['threshold']:.1f})",
                  flush=True)
    detected = [f for f in forces
                if all(r["detected_within_50ms"] for r in rows if r["force_n"] == f)]
    smallest = min(detected) if detected else None
    latencies = [r["detect_latency_ms"] for r in rows if r["force_n"] == smallest]
    return {"planner": planner, "trials": trials, "rows": rows,
            "smallest_detected_within_50ms_n": smallest,
            "latency_ms_at_smallest": latencies}


def bench_cost(model_names: list[str], ticks: int = 2000) -> dict:
    """Wall time of MonitorCore.step on a recorded expert walk (one thread)."""
    loop = walk_loop(WalkConfig(planner="expert", monitor=MonitorConfig(threshold=1e12)))
    records = [loop.step() for _ in range(ticks)]
    out = {}
    for name in model_names:
        core = MonitorCore(MonitorConfig(model_path=DEFAULT_MODEL.parents[1] / name / "model.pt",
                                         threshold=1e12))
        inference, other = [], []
        for record in records:
            t0 = time.perf_counter()
            core.step(record.state, record.gait)
            dt = time.perf_counter() - t0
            features = core.features
            if features.ready:  # an encode + decode happens every `every_ticks`
                due = (features.count - features.capacity) % core.config.every_ticks == 0
                (inference if due else other).append(dt)
        out[name] = {"tick_with_encode_decode": percentiles_ms(inference),
                     "tick_without": percentiles_ms(other)}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--planner", default="vae", choices=["vae", "expert"])
    parser.add_argument("--commands", default="none", choices=["none", "random"])
    parser.add_argument("--nominal-minutes", type=float, default=2.0)
    parser.add_argument("--forces", default="40,60,80,100,125,150")
    parser.add_argument("--trials", type=int, default=3)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--skip", default="", help="comma list of: nominal, sweep, cost")
    args = parser.parse_args()
    skip = set(filter(None, args.skip.split(",")))
    results: dict = {}
    if "cost" not in skip:
        results["cost"] = bench_cost(["anymal_b_l125_w256", "anymal_b_l6_w128"])
        print(results["cost"], flush=True)
    if "sweep" not in skip:
        forces = [float(f) for f in args.forces.split(",")]
        results["sweep"] = bench_sweep(args.planner, forces, args.trials)
        print("smallest detected push:", results["sweep"]["smallest_detected_within_50ms_n"],
              "N, latency", results["sweep"]["latency_ms_at_smallest"], "ms", flush=True)
    if "nominal" not in skip and args.nominal_minutes > 0:
        results["nominal"] = bench_nominal(args.planner, args.nominal_minutes, args.seed,
                                           args.commands)
        print("nominal:", {k: v for k, v in results["nominal"].items() if k != "elbo"},
              flush=True)
    save("monitor", results)


if __name__ == "__main__":
    main()
