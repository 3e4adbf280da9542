"""Where each service's CPU goes inside the running loop: ``bench.loop``'s real-time walk with
py-spy sampling every process at once. py-spy runs SCHED_FIFO above the control loop (below, the
real-time services starve it: 39 samples of the WBC's 12 s); it pauses a process briefly for each
sample (so its idle time is told apart from its work), and ``--native`` adds native frames; the
loop's own numbers in this run are therefore worse than ``bench.loop``'s.

    python -m bench.profile_loop [--seconds 20] [--profile-s 10] [--top 12] [--native]

For each process: the samples' share by the innermost Python or native function (self) and by
every function on the stack (inclusive), from py-spy's raw collapsed stacks, kept in
``bench/results/profiles/<service>.txt``.
"""

from __future__ import annotations

import argparse
import collections
import subprocess
import sys
import threading
import time
from pathlib import Path

from bench.common import RESULTS_DIR, save
from bench.loop import measure

PY_SPY = str(Path(sys.executable).with_name("py-spy"))
PY_SPY_PRIORITY = 80  # SCHED_FIFO, above the sim's 60 (the sleep floor's 90 stays above it)


def summarise(raw: Path, top: int) -> dict:
    """Self and inclusive shares [%] of the top functions in a py-spy raw file."""
    self_counts: collections.Counter[str] = collections.Counter()
    inclusive: collections.Counter[str] = collections.Counter()
    total = 0
    for line in raw.read_text().splitlines():
        stack, _, count_text = line.rpartition(" ")
        if not stack:
            continue
        count = int(count_text)
        frames = [f.split(" (")[0] + " (" + f.split(" (")[1].split(":")[0] + ")"
                  if " (" in f else f for f in stack.split(";")]
        total += count
        self_counts[frames[-1]] += count
        for frame in set(frames):
            inclusive[frame] += count

    def share(counter: collections.Counter[str]) -> list[tuple[str, float]]:
        return [(name, 100.0 * n / total) for name, n in counter.most_common(top)]

    return {"samples": total, "self": share(self_counts), "inclusive": share(inclusive)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--profile-s", type=float, default=10.0)
    parser.add_argument("--top", type=int, default=12)
    parser.add_argument("--native", action="store_true", help="native frames (pauses the process)")
    parser.add_argument("--gil", action="store_true",
                        help="only the thread holding the GIL (the Python work, no waits)")
    args = parser.parse_args()
    out_dir = RESULTS_DIR / "profiles"
    out_dir.mkdir(parents=True, exist_ok=True)
    spies: dict[str, subprocess.Popen] = {}

    def start_profilers(pids: dict[str, int]) -> None:
        def run() -> None:
            time.sleep(2.0)  # past the start-up
            for name, pid in pids.items():
                spies[name] = subprocess.Popen(
                    ["chrt", "-f", str(PY_SPY_PRIORITY), PY_SPY, "record", "-p", str(pid),
                     "-d", f"{args.profile_s:g}", "-r", "100",
                     *(["--native"] if args.native else []), *(["--gil"] if args.gil else []),
                     "-f", "raw", "-o", str(out_dir / f"{name}.txt")],
                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        threading.Thread(target=run, daemon=True).start()

    result = measure("anymal_b", args.seconds, "vae", walk=True, while_running=start_profilers)
    for spy in spies.values():
        spy.wait(timeout=60)
    summaries = {}
    for name in spies:
        raw = out_dir / f"{name}.txt"
        if not raw.exists():
            continue
        summaries[name] = summary = summarise(raw, args.top)
        print(f"\n{name}: CPU {result['cpu_cores'].get(name, float('nan')):.2f} cores, "
              f"{summary['samples']} samples")
        for (fn, pct), (fn_i, pct_i) in zip(summary["self"], summary["inclusive"], strict=False):
            print(f"  self {pct:5.1f} % {fn[:60]:60s} | incl {pct_i:5.1f} % {fn_i[:60]}")
    save("profile_loop", {"loop": result, "profiles": summaries})


if __name__ == "__main__":
    main()
