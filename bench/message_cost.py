"""What one message costs in CPU at the loop's rate: a publisher process and subscriber processes
on loopback, 400 Hz, each process's CPU per message from /proc, for each way of receiving and
each Zenoh thread layout; beside it, what one 400 Hz wake-up of a bare sleeping loop costs.

    python -m bench.message_cost [--seconds 8] [--payload-bytes 1000 11000] [--subscribers 1 4]

Deliveries: ``queue`` = the network thread queues the payload for a Python dispatch thread (the
service runtime before 2026-12-21), ``direct`` = the handler runs on the network thread (the
runtime's one network thread keeps the arrival order), ``fifo`` = zenoh's FIFO channel read by a
Python thread. Thread layouts: ``default`` = zenoh's own runtime pools, ``lean`` =
:data:`vaeloco.shared.zenoh_settings.LEAN_RUNTIME` (one network thread, one transmit thread).
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import subprocess
import sys
import threading
import time

from bench.common import save
from bench.loop import cpu_s as process_cpu_s
from tests.helpers import free_port
from vaeloco.shared.clock import CONTROL_RATE_HZ, TICK_S
from vaeloco.shared.zenoh_settings import LEAN_RUNTIME, ZENOH_RUNTIME_ENV

KEY = "bench/message_cost"
DELIVERIES = ("queue", "direct", "fifo")
LAYOUTS = ("default", "lean")


def cpu_s() -> float:
    """User + system CPU seconds of this process so far (bench.loop's reading of /proc)."""
    return process_cpu_s(os.getpid())


def _config(endpoint: str, listen: bool):
    import zenoh

    config = zenoh.Config()
    config.insert_json5("mode", '"peer"')
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("timestamping/enabled", "true")
    config.insert_json5("listen/endpoints", json.dumps([endpoint] if listen else []))
    config.insert_json5("connect/endpoints", json.dumps([] if listen else [endpoint]))
    return config


def publish(endpoint: str, messages: int, payload_bytes: int, subscribers: int) -> None:
    import zenoh

    session = zenoh.open(_config(endpoint, listen=True))
    pub = session.declare_publisher(KEY, express=True,
                                    congestion_control=zenoh.CongestionControl.BLOCK)
    deadline = time.monotonic() + 30.0
    while not pub.matching_status.matching and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(1.0 + 0.3 * subscribers)  # every subscriber connected
    payload = b"x" * payload_bytes
    start_cpu, start = cpu_s(), time.monotonic()
    next_s = start
    for _ in range(messages):
        pub.put(payload)
        next_s += TICK_S
        pause = next_s - time.monotonic()
        if pause > 0:
            time.sleep(pause)
    print(json.dumps({"role": "pub", "us_per_msg": 1e6 * (cpu_s() - start_cpu) / messages,
                      "seconds": time.monotonic() - start}), flush=True)
    time.sleep(1.0)
    session.close()


def subscribe(endpoint: str, messages: int, delivery: str) -> None:
    import zenoh

    session = zenoh.open(_config(endpoint, listen=False))
    count = [0]
    first: list[float] = []
    done = threading.Event()

    def handle(_payload: bytes, _key: str) -> None:
        count[0] += 1
        if count[0] == 1:
            first.append(cpu_s())
        if count[0] >= messages:
            done.set()

    if delivery == "queue":
        inbox: queue.SimpleQueue = queue.SimpleQueue()
        sub = session.declare_subscriber(KEY, zenoh.handlers.Callback(
            lambda s: inbox.put((s.payload.to_bytes(), str(s.key_expr))), indirect=False))

        def dispatch() -> None:
            while not done.is_set():
                handle(*inbox.get())
        threading.Thread(target=dispatch, daemon=True).start()
    elif delivery == "direct":
        lock = threading.Lock()

        def on_sample(sample: zenoh.Sample) -> None:
            with lock:
                handle(sample.payload.to_bytes(), str(sample.key_expr))
        sub = session.declare_subscriber(KEY, zenoh.handlers.Callback(on_sample, indirect=False))
    else:
        sub = session.declare_subscriber(KEY, zenoh.handlers.FifoChannel(256))

        def read() -> None:
            while not done.is_set():
                sample = sub.recv()
                handle(sample.payload.to_bytes(), str(sample.key_expr))
        threading.Thread(target=read, daemon=True).start()
    done.wait(60.0 + messages * TICK_S)
    used = cpu_s() - first[0] if first else float("nan")
    print(json.dumps({"role": "sub", "us_per_msg": 1e6 * used / max(count[0], 1),
                      "received": count[0]}), flush=True)
    sub.undeclare()
    session.close()


def sleep_wake_us(seconds: float) -> float:
    """CPU of one wake-up of a loop that only sleeps to each 400 Hz deadline."""
    ticks = round(seconds / TICK_S)
    start_cpu = cpu_s()
    next_s = time.monotonic()
    for _ in range(ticks):
        next_s += TICK_S
        pause = next_s - time.monotonic()
        if pause > 0:
            time.sleep(pause)
    return 1e6 * (cpu_s() - start_cpu) / ticks


def one_case(seconds: float, payload_bytes: int, subscribers: int, delivery: str,
             layout: str) -> dict:
    """Publisher + subscribers as separate processes; their CPU per message."""
    env = dict(os.environ)
    env.pop(ZENOH_RUNTIME_ENV, None)
    if layout == "lean":
        env[ZENOH_RUNTIME_ENV] = LEAN_RUNTIME
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    messages = round(seconds * CONTROL_RATE_HZ)
    me = [sys.executable, "-m", "bench.message_cost", "--endpoint", endpoint,
          "--messages", str(messages)]
    pub = subprocess.Popen([*me, "--role", "pub", "--payload-bytes", str(payload_bytes),
                            "--subscribers", str(subscribers)], env=env, stdout=subprocess.PIPE,
                           text=True)
    time.sleep(1.0)
    subs = [subprocess.Popen([*me, "--role", "sub", "--delivery", delivery], env=env,
                             stdout=subprocess.PIPE, text=True) for _ in range(subscribers)]
    pub_out = json.loads(pub.communicate(timeout=seconds + 90)[0].strip().splitlines()[-1])
    sub_outs = [json.loads(s.communicate(timeout=60)[0].strip().splitlines()[-1]) for s in subs]
    lost = sum(messages - s["received"] for s in sub_outs)
    return {"payload_bytes": payload_bytes, "subscribers": subscribers, "delivery": delivery,
            "layout": layout, "publisher_us_per_msg": pub_out["us_per_msg"],
            "subscriber_us_per_msg": sum(s["us_per_msg"] for s in sub_outs) / len(sub_outs),
            "lost": lost}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=8.0)
    parser.add_argument("--payload-bytes", type=int, nargs="+", default=[1000, 11000])
    parser.add_argument("--subscribers", type=int, nargs="+", default=[1, 4])
    parser.add_argument("--delivery", nargs="+", default=list(DELIVERIES), choices=DELIVERIES)
    parser.add_argument("--layout", nargs="+", default=list(LAYOUTS), choices=LAYOUTS)
    parser.add_argument("--role", choices=("pub", "sub"), help=argparse.SUPPRESS)
    parser.add_argument("--endpoint", help=argparse.SUPPRESS)
    parser.add_argument("--messages", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.role == "pub":
        publish(args.endpoint, args.messages, args.payload_bytes[0], args.subscribers[0])
        return
    if args.role == "sub":
        subscribe(args.endpoint, args.messages, args.delivery[0])
        return
    wake_us = sleep_wake_us(min(args.seconds, 5.0))
    print(f"a bare 400 Hz sleep loop: {wake_us:.1f} us of CPU per wake-up")
    rows = []
    for payload_bytes in args.payload_bytes:
        for subscribers in args.subscribers:
            for layout in args.layout:
                for delivery in args.delivery:
                    row = one_case(args.seconds, payload_bytes, subscribers, delivery, layout)
                    rows.append(row)
                    print(f"{payload_bytes:6d} B, {subscribers} subscriber(s), {layout:7s} "
                          f"{delivery:6s}: publisher {row['publisher_us_per_msg']:6.1f} us/put, "
                          f"subscriber {row['subscriber_us_per_msg']:6.1f} us/message, lost "
                          f"{row['lost']}", flush=True)
    save("message_cost", {"sleep_wake_us": wake_us, "seconds": args.seconds, "cases": rows})


if __name__ == "__main__":
    main()
