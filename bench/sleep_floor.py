"""The machine's own floor for a 400 Hz loop: a process that does nothing but sleep to each
tick's deadline and measures how late it wakes. It runs SCHED_FIFO above every service (so the
services cannot delay it: what it sees is the machine's and the hypervisor's own jitter).

Run beside the stack (``bench.loop`` starts it for the same seconds), its late wake-ups are what
no code change in the services can remove: a tick woken more than ``--late-ms`` after its
deadline counts as a floor miss.

    python -m bench.sleep_floor [--seconds 30] [--late-ms 1.0]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from vaeloco.shared.clock import TICK_S

FLOOR_PRIORITY = 90  # above every service's SCHED_FIFO priority (shared.runtime)


def sleep_floor(seconds: float, late_ms: float = 1.0, realtime: bool = True) -> dict:
    """Sleep to every tick's deadline for ``seconds``; the lateness of each wake-up."""
    scheduling = "normal"
    if realtime and hasattr(os, "sched_setscheduler"):
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(FLOOR_PRIORITY))
            scheduling = "SCHED_FIFO"
        except PermissionError:
            pass
    ticks = round(seconds / TICK_S)
    late = np.empty(ticks)
    next_s = time.monotonic() + TICK_S
    for i in range(ticks):
        pause = next_s - time.monotonic()
        if pause > 0:
            time.sleep(pause)
        late[i] = time.monotonic() - next_s
        next_s += TICK_S
    late_ms_values = 1e3 * late
    return {"ticks": ticks, "scheduling": scheduling, "late_threshold_ms": late_ms,
            "late_p50_ms": float(np.percentile(late_ms_values, 50)),
            "late_p99_ms": float(np.percentile(late_ms_values, 99)),
            "late_max_ms": float(late_ms_values.max()),
            "floor_misses": int((late_ms_values > late_ms).sum()),
            "floor_miss_percent": float(100.0 * (late_ms_values > late_ms).mean())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--late-ms", type=float, default=1.0)
    args = parser.parse_args()
    print(json.dumps(sleep_floor(args.seconds, args.late_ms)), flush=True)


if __name__ == "__main__":
    main()
