"""How much a SIGKILLed recorder loses inside the real-time walking stack.

``vaeloco up --record DIR`` in real time (the VAE demo square, every service a process, access
control on), the recorder killed with SIGKILL ``--kill-after`` seconds after the stack says
"running", ``vaeloco log recover`` on its file, then the receive time of the last recorded state
against the moment of the kill, and the states missing inside the recovered span.

    python -m bench.recorder_kill [--kill-after 60] [--runs 1] [--busy 0]

``--busy N`` adds N busy-looping processes at normal priority for the whole run (a loaded
machine: the recorder's spool must keep up anyway).
"""

from __future__ import annotations

import argparse
import collections
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from bench.common import save
from vaeloco import log


def child_pids(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-o", "pid=,args=", "--ppid", str(pid)], capture_output=True,
                         text=True, check=False).stdout
    return [int(line.split()[0]) for line in out.splitlines() if "run recorder" in line]


def one_run(kill_after_s: float, out_dir: Path) -> dict:
    duration_s = kill_after_s + 15.0
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    up = subprocess.Popen([sys.executable, "-m", "vaeloco.cli", "up", "--duration",
                           f"{duration_s:g}", "--record", str(out_dir), "--port", "0"],
                          stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True, env=env, start_new_session=True)
    try:
        running_at = None
        for line in up.stdout:
            if line.startswith("running"):
                running_at = time.time()
                break
        if running_at is None:
            raise RuntimeError("vaeloco up never said running")
        # keep reading: a full pipe would block every service that logs to it
        threading.Thread(target=collections.deque, args=(up.stdout, 0), daemon=True).start()
        recorders = child_pids(up.pid)
        if len(recorders) != 1:
            raise RuntimeError(f"expected one recorder process, found {recorders}")
        time.sleep(max(0.0, running_at + kill_after_s - time.time()))
        os.kill(recorders[0], signal.SIGKILL)
        killed_ns = time.time_ns()
    finally:
        up.send_signal(signal.SIGINT)
        try:
            up.wait(timeout=60)
        except subprocess.TimeoutExpired:  # the launcher and every service it started
            os.killpg(up.pid, signal.SIGKILL)
            up.wait()
    killed = sorted(p for p in out_dir.glob("*.mcap") if "_restart" not in p.name)[0]
    fixed = out_dir / "recovered.mcap"
    recovered = subprocess.run([sys.executable, "-m", "vaeloco.cli", "log", "recover",
                                str(killed), str(fixed)], capture_output=True, text=True)
    if recovered.returncode != 0:
        raise RuntimeError(recovered.stderr)
    states = log.load(fixed)["sim/state"]
    ks = np.asarray(states["k"], dtype=int)
    last_ns = int(states.log_time_ns.max())
    return {"kill_after_s": kill_after_s, "states": int(ks.size),
            "missing_inside": int(ks.max() - ks.min() + 1 - np.unique(ks).size),
            "lost_s": (killed_ns - last_ns) * 1e-9}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kill-after", type=float, default=60.0)
    parser.add_argument("--runs", type=int, default=1)
    parser.add_argument("--busy", type=int, default=0, help="busy-looping processes beside")
    args = parser.parse_args()
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"])
            for _ in range(args.busy)]
    runs = []
    try:
        for i in range(args.runs):
            with tempfile.TemporaryDirectory(prefix="recorder_kill_") as tmp:
                result = one_run(args.kill_after, Path(tmp))
            runs.append({**result, "busy_processes": args.busy})
            print(f"run {i + 1}: lost {result['lost_s']:.2f} s after "
                  f"{result['kill_after_s']:g} s, {result['states']} states recovered, "
                  f"{result['missing_inside']} missing inside", flush=True)
    finally:
        for process in busy:
            process.kill()
    name = "recorder_kill" if args.busy == 0 else f"recorder_kill_busy{args.busy}"
    save(name, {"runs": runs, "lost_s_max": max(r["lost_s"] for r in runs)})


if __name__ == "__main__":
    main()
