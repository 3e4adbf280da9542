"""Zenoh one-way latency of ``sim/state`` at 400 Hz from the real sim process to a subscriber.

Starts a router and the sim (real time) as separate processes on loopback, subscribes like a
service would, and compares each sample's attached send time with its arrival time.

    python -m bench.zenoh_latency [--seconds 20] [--robot anymal_b]
"""

from __future__ import annotations

import argparse
import threading
import time

import numpy as np

from bench.common import percentiles_ms, save
from tests.helpers import loopback_system, wait_alive
from vaeloco.shared.clock import TICK_S, ticks_in
from vaeloco.shared.keys import Keys
from vaeloco.shared.messages import RobotState, decode
from vaeloco.shared.runtime import send_time_ns
from vaeloco.shared.zenoh_settings import ZenohSettings


def measure(robot: str, seconds: float) -> dict:
    keys = Keys(robot)
    latencies_s: list[float] = []
    ks: list[int] = []
    sizes: list[int] = []
    lock = threading.Lock()
    with loopback_system() as procs:
        import zenoh

        # Join as a peer, exactly like a service.
        session = zenoh.open(ZenohSettings(connect=(procs.endpoint,)).to_config())

        def on_state(sample: zenoh.Sample) -> None:
            arrived_ns = time.time_ns()
            payload = sample.payload.to_bytes()
            state = decode(payload, RobotState)
            sent_ns = send_time_ns(sample)
            with lock:
                ks.append(state.k)
                sizes.append(len(payload))
                if sent_ns is not None:
                    latencies_s.append((arrived_ns - sent_ns) * 1e-9)

        sub = session.declare_subscriber(keys.state, on_state)
        sim = procs.start("run", "sim", "--robot", robot, "--duration", f"{seconds:g}")
        wait_alive(session, keys.alive("sim"))
        sim.wait(timeout=seconds + 60)
        time.sleep(0.2)
        sub.undeclare()
        session.close()
    expected = ticks_in(seconds) + 1
    return {"latency": percentiles_ms(latencies_s), "received": len(ks), "expected": expected,
            "lost": expected - len(set(ks)), "payload_bytes": int(np.median(sizes))}


def scheduler_jitter(ticks: int = 2000) -> dict:
    """How late a plain 2.5 ms sleep wakes up on this machine: the floor under every p99 here."""
    late_s = np.empty(ticks)
    for i in range(ticks):
        t0 = time.perf_counter()
        time.sleep(TICK_S)
        late_s[i] = time.perf_counter() - t0 - TICK_S
    return percentiles_ms(late_s)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--robot", default="anymal_b")
    args = parser.parse_args()
    jitter = scheduler_jitter()
    result = measure(args.robot, args.seconds) | {"sleep_overshoot": jitter}
    lat = result["latency"]
    print(f"sim/state one-way latency over {result['received']} samples "
          f"({result['payload_bytes']} B): p50 {1e3 * lat['p50_ms']:.0f} µs, "
          f"p99 {1e3 * lat['p99_ms']:.0f} µs, max {1e3 * lat['max_ms']:.0f} µs; "
          f"lost {result['lost']} of {result['expected']}")
    print(f"baseline: a 2.5 ms sleep overshoots by p50 {1e3 * jitter['p50_ms']:.0f} µs, "
          f"p99 {1e3 * jitter['p99_ms']:.0f} µs, max {1e3 * jitter['max_ms']:.0f} µs")
    save("zenoh_latency", result)


if __name__ == "__main__":
    main()
