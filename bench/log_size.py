"""Log size and recorder CPU per robot-second, for the walking demo's traffic.

The whole walking system (sim, VAE planner, WBC, operator, ELBO monitor) runs in one process in
lockstep; every message a service would publish is encoded as on the wire (state, plan, command,
latent at 400 Hz, ELBO at 200 Hz, gait on change). The recorder's writer then logs the same
payload stream, timed with the process clock; with ``--before REV`` the writer of that git
revision (the JSON log form) logs it too, for the before / after table.

    python -m bench.log_size [--seconds 20] [--before 111bac7]
"""

from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.common import save
from vaeloco.loops import WalkConfig, walk_loop
from vaeloco.services.recorder.mcap_log import McapLogWriter
from vaeloco.shared.clock import TICK_S
from vaeloco.shared.keys import Keys
from vaeloco.shared.messages import encode

ROBOT = "anymal_b"


def demo_traffic(seconds: float) -> list[tuple[str, bytes, int]]:
    """(key, payload, receive time) of ``seconds`` of walking: stand 1 s, then trot at 0.3 m/s."""
    keys = Keys(ROBOT)
    loop = walk_loop(WalkConfig(robot=ROBOT))
    traffic: list[tuple[str, bytes, int]] = []
    t0_ns = time.time_ns()
    gait = None
    amplitude = loop.planner.latent.drive_amplitude
    for k in range(round(seconds / TICK_S)):
        if k == round(1.0 / TICK_S):
            loop.request(swing_s=0.3, stance_s=0.075, amplitude=amplitude, vx=0.3)
        tick = loop.step()
        now_ns = t0_ns + k * 2_500_000
        if tick.gait is not None and tick.gait != gait:
            gait = tick.gait
            traffic.append((keys.gait, encode(gait), now_ns))
        traffic.append((keys.state, encode(tick.state), now_ns))
        traffic.append((keys.plan, encode(tick.plan), now_ns + 400_000))
        latent = loop.planner.latent_message(tick.plan.seq)
        if latent is not None:
            traffic.append((keys.latent, encode(latent), now_ns + 450_000))
        traffic.append((keys.command, encode(tick.output.command), now_ns + 700_000))
        if tick.monitor is not None:
            for key, message in ((keys.elbo, tick.monitor.elbo), (keys.event, tick.monitor.event)):
                if message is not None:
                    traffic.append((key, encode(message), now_ns + 800_000))
    return traffic


def _writer_of(revision: str) -> type:
    """``McapLogWriter`` as it was at a git revision (loaded from ``git show``)."""
    source = subprocess.run(["git", "show", f"{revision}:services/recorder/mcap_log.py"],
                            capture_output=True, text=True, check=True).stdout
    path = Path(tempfile.mkdtemp()) / "mcap_log_before.py"
    path.write_text(source)
    spec = importlib.util.spec_from_file_location("mcap_log_before", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules["mcap_log_before"] = module
    spec.loader.exec_module(module)
    return module.McapLogWriter


def log_traffic(make_writer, traffic: list[tuple[str, bytes, int]], path: Path) -> float:
    """Process CPU seconds to write and close the log."""
    start = time.process_time()
    writer = make_writer(path)
    for key, payload, receive_ns in traffic:
        writer.write(key, payload, receive_ns)
    writer.close()
    return time.process_time() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="robot seconds of walking")
    parser.add_argument("--before", default=None, help="git revision of the writer to compare")
    args = parser.parse_args()
    traffic = demo_traffic(args.seconds)
    out_dir = Path(tempfile.mkdtemp(prefix="vaeloco-log-size-"))
    rows = {}
    writers = {"after": lambda p: McapLogWriter(p, ROBOT)}
    if args.before:
        before = _writer_of(args.before)
        writers = {"before": lambda p: before(p), **writers}
    print(f"{len(traffic)} messages, {args.seconds:.0f} robot-s of walking "
          f"({len(traffic) / args.seconds:.0f} msg/s)")
    print(f"{'writer':<8} {'MB/robot-s':>11} {'GB/hour':>8} {'CPU ms/robot-s':>15} "
          f"{'CPU share':>10}")
    for name, make in writers.items():
        path = out_dir / f"{name}.mcap"
        cpu_s = log_traffic(make, traffic, path)
        size = path.stat().st_size
        rows[name] = {"bytes_per_robot_s": size / args.seconds,
                      "gb_per_hour": size / args.seconds * 3600 / 1e9,
                      "cpu_ms_per_robot_s": 1e3 * cpu_s / args.seconds,
                      "cpu_share_of_one_core": cpu_s / args.seconds, "bytes": size}
        r = rows[name]
        print(f"{name:<8} {r['bytes_per_robot_s'] / 1e6:>11.3f} {r['gb_per_hour']:>8.2f} "
              f"{r['cpu_ms_per_robot_s']:>15.0f} {r['cpu_share_of_one_core']:>10.1%}")
    save("log_size", {"seconds": args.seconds, "messages": len(traffic), "writers": rows,
                      "before_revision": args.before})


if __name__ == "__main__":
    main()
