"""Recorder headroom: the highest message rate the recorder process writes with nothing lost.

A router and a real recorder process run on loopback; this process publishes RobotState-sized
messages at stepped rates (each on its own key, with sequence numbers), then the MCAP file is read
back and each rate's messages are counted.

    python -m bench.recorder [--seconds 3] [--rates 400,1000,2000,4000,8000]
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from pathlib import Path

import numpy as np
import zenoh

from bench.common import save
from tests.helpers import loopback_system, wait_alive
from vaeloco import log
from vaeloco.services.sim.core import SimCore
from vaeloco.shared.keys import Keys
from vaeloco.shared.messages import encode
from vaeloco.shared.zenoh_settings import ZenohSettings


def publish_at(pub: zenoh.Publisher, payloads: list[bytes], rate_hz: float) -> float:
    """Publish the payloads paced at ``rate_hz`` (in 5 ms bursts); returns the achieved rate."""
    period_s = 1.0 / rate_hz
    start = time.perf_counter()
    for i, payload in enumerate(payloads):
        due = start + i * period_s
        now = time.perf_counter()
        if due - now > 0.005:
            time.sleep(due - now)
        pub.put(payload)
    return len(payloads) / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="seconds at each rate")
    parser.add_argument("--rates", default="400,1000,2000,4000,8000")
    args = parser.parse_args()
    rates = [float(r) for r in args.rates.split(",")]
    keys = Keys("anymal_b")
    core = SimCore()
    out_dir = Path(tempfile.mkdtemp(prefix="vaeloco-bench-"))
    achieved = {}
    with loopback_system() as procs:
        session = zenoh.open(ZenohSettings(connect=(procs.endpoint,)).to_config())
        recorder = procs.start("run", "recorder", "--out", str(out_dir), "--file-name", "b.mcap")
        wait_alive(session, keys.alive("recorder"))
        time.sleep(0.5)
        for rate in rates:
            n = round(rate * args.seconds)
            states = [encode(dataclasses.replace(core.state, k=k, seq=k)) for k in range(n)]
            pub = session.declare_publisher(keys.of("bench", f"rate_{int(rate)}"),
                                            express=False)
            achieved[rate] = publish_at(pub, states, rate)
            pub.undeclare()
            time.sleep(1.0)
        session.close()
        time.sleep(1.0)
        procs.stop_all()
        assert recorder.returncode == 0
    counts = {}
    for topic, channel in log.load(out_dir / "b.mcap").channels.items():
        if "/bench/rate_" in topic:
            counts[float(topic.rsplit("_", 1)[1])] = set(channel["seq"].tolist())
    results = []
    print(f"{'target Hz':>10} {'sent Hz':>9} {'recorded':>9} {'lost':>6}")
    for rate in rates:
        n = round(rate * args.seconds)
        got = len(counts.get(rate, ()))
        results.append({"target_hz": rate, "achieved_hz": achieved[rate], "sent": n,
                        "recorded": got, "lost": n - got})
        print(f"{rate:>10.0f} {achieved[rate]:>9.0f} {got:>9} {n - got:>6}")
    lossless = [r["achieved_hz"] for r in results if r["lost"] == 0]
    headroom = max(lossless) if lossless else 0.0
    print(f"highest rate with nothing lost: {headroom:.0f} msg/s "
          f"(a walking system publishes ≈ {3 * 400 + 400} msg/s)")
    save("recorder", {"rates": results, "lossless_max_hz": headroom,
                      "payload_bytes": int(np.median([len(s) for s in states]))})


if __name__ == "__main__":
    main()
