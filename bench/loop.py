"""The whole loop over Zenoh in real time with every service and the recorder running:
deadline misses of the sim (command k not in by tick k+1) and state → command latency.

    python -m bench.loop [--seconds 30] [--robot anymal_b] [--planner-mode stand]
"""

from __future__ import annotations

import argparse
import tempfile
import threading
import time
from pathlib import Path

import msgpack
import zenoh

from bench.common import percentiles_ms, save
from shared.keys import Keys
from shared.messages import Stats, decode
from shared.runtime import send_time_ns
from shared.zenoh_settings import ZenohSettings
from tests.helpers import loopback_system, wait_alive


def measure(robot: str, seconds: float, planner_mode: str) -> dict:
    keys = Keys(robot)
    sent: dict[str, dict[int, int]] = {"state": {}, "plan": {}, "command": {}}
    stats: list[Stats] = []
    lock = threading.Lock()

    def stamp(name: str):
        def on_sample(sample: zenoh.Sample) -> None:
            # Only the tick: a full validating decode here would load the machine under test.
            k = msgpack.unpackb(sample.payload.to_bytes())["k"]
            with lock:
                sent[name][k] = send_time_ns(sample)
        return on_sample

    with loopback_system() as procs, tempfile.TemporaryDirectory() as runs:
        session = zenoh.open(ZenohSettings(connect=(procs.endpoint,)).to_config())
        subs = [session.declare_subscriber(keys.state, stamp("state")),
                session.declare_subscriber(keys.plan, stamp("plan")),
                session.declare_subscriber(keys.command, stamp("command")),
                session.declare_subscriber(keys.stats("sim"), lambda s: stats.append(
                    decode(s.payload.to_bytes(), Stats)))]
        for service, args in (("recorder", ["--out", str(Path(runs))]), ("operator", []),
                              ("wbc", []), ("planner", ["--planner-mode", planner_mode])):
            procs.start("run", service, "--robot", robot, *args)
            wait_alive(session, keys.alive(service))
        sim = procs.start("run", "sim", "--robot", robot, "--duration", f"{seconds:g}")
        sim.wait(timeout=seconds + 60)
        time.sleep(1.2)  # the sim's last heartbeat
        for sub in subs:
            sub.undeclare()
        session.close()
    ticks = round(seconds * 400)
    state_to_command = [(sent["command"][k] - t) * 1e-9 for k, t in sent["state"].items()
                        if k in sent["command"]]
    state_to_plan = [(sent["plan"][k] - t) * 1e-9 for k, t in sent["state"].items()
                     if k in sent["plan"]]
    misses = stats[-1].deadline_misses if stats else -1
    return {"ticks": ticks, "deadline_misses": misses, "miss_percent": 100.0 * misses / ticks,
            "commands": len(sent["command"]), "state_to_command": percentiles_ms(state_to_command),
            "state_to_plan": percentiles_ms(state_to_plan),
            "sim_loop_p99_ms": stats[-1].loop_p99_ms if stats else None}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--robot", default="anymal_b")
    parser.add_argument("--planner-mode", default="stand")
    args = parser.parse_args()
    r = measure(args.robot, args.seconds, args.planner_mode)
    s2c, s2p = r["state_to_command"], r["state_to_plan"]
    print(f"{args.robot}, planner {args.planner_mode}, {args.seconds:g} s real time: deadline "
          f"misses {r['deadline_misses']} / {r['ticks']} ({r['miss_percent']:.2f} %)")
    print(f"state → command p50 {s2c['p50_ms']:.3f} ms, p99 {s2c['p99_ms']:.3f} ms, "
          f"max {s2c['max_ms']:.1f} ms; state → plan p50 {s2p['p50_ms']:.3f} ms, "
          f"p99 {s2p['p99_ms']:.3f} ms")
    save(f"loop_{args.robot}_{args.planner_mode}", r | {"robot": args.robot,
                                                         "planner_mode": args.planner_mode})


if __name__ == "__main__":
    main()
