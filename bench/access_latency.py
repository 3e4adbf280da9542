"""What access control costs: one-way latency of ``sim/state`` (400 Hz, the real sim process)
to a subscriber, with services as peers of an open system (direct links), as clients of an open
router, and as clients of a router that checks logins and the ACL (what ``vaeloco up`` runs).

    python -m bench.access_latency [--seconds 10] [--robot anymal_b]
"""

from __future__ import annotations

import argparse
import tempfile
import threading
import time
from pathlib import Path

from bench.common import percentiles_ms, save
from tests.helpers import loopback_system, wait_alive
from vaeloco.credentials import make
from vaeloco.shared.clock import ticks_in
from vaeloco.shared.keys import Keys
from vaeloco.shared.runtime import send_time_ns
from vaeloco.shared.zenoh_settings import ENV_LISTEN, ENV_MODE, ZenohSettings

TOPOLOGIES = ("peers, open", "clients, open router", "clients, router with logins and ACL")


def measure(robot: str, seconds: float, topology: str) -> dict:
    import zenoh

    keys = Keys(robot)
    latencies_s: list[float] = []
    lock = threading.Lock()
    with tempfile.TemporaryDirectory() as tmp:
        credentials = make(Path(tmp)) if "ACL" in topology else None
        with loopback_system(credentials) as procs:
            if topology.startswith("clients, open"):
                procs.env |= {ENV_MODE: "client", ENV_LISTEN: ""}
            mode = "peer" if topology.startswith("peers") else "client"
            settings = ZenohSettings(mode=mode, connect=(procs.endpoint,),
                                     listen=("tcp/127.0.0.1:0",) if mode == "peer" else (),
                                     credentials=credentials, user="recorder")
            session = zenoh.open(settings.to_config())

            def on_state(sample: zenoh.Sample) -> None:
                arrived_ns = time.time_ns()
                sent_ns = send_time_ns(sample)
                if sent_ns is not None:
                    with lock:
                        latencies_s.append((arrived_ns - sent_ns) * 1e-9)

            sub = session.declare_subscriber(keys.state, on_state)
            sim = procs.start("run", "sim", "--robot", robot, "--duration", f"{seconds:g}")
            wait_alive(session, keys.alive("sim"))
            sim.wait(timeout=seconds + 60)
            time.sleep(0.2)
            sub.undeclare()
            session.close()
    return {"latency": percentiles_ms(latencies_s), "received": len(latencies_s),
            "expected": ticks_in(seconds) + 1}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--robot", default="anymal_b")
    args = parser.parse_args()
    results = {}
    for topology in TOPOLOGIES:
        result = results[topology] = measure(args.robot, args.seconds, topology)
        lat = result["latency"]
        print(f"{topology}: p50 {1e3 * lat['p50_ms']:.0f} µs, p99 {1e3 * lat['p99_ms']:.0f} µs, "
              f"max {1e3 * lat['max_ms']:.0f} µs over {result['received']} of "
              f"{result['expected']} states", flush=True)
    save("access_latency", results)


if __name__ == "__main__":
    main()
