"""Zenoh adapter of the recorder: subscribe to ``vaeloco/<robot>/**``, write one MCAP per run.

The Zenoh callback only enqueues (key, payload, receive time, sender time); a writer thread
decodes and re-encodes (``shared/log_stream``), so a burst never blocks the network threads.
SIGINT/SIGTERM drain the queue and finish the file. When the writer falls more than
``MAX_LAG_S`` behind the traffic (the age of the sample it is writing), it says so on its stats
(``mode``: "recording, 2.3 s behind") and in its log.
"""

from __future__ import annotations

import logging
import queue
import time
from datetime import UTC, datetime
from pathlib import Path

from vaeloco.services.recorder.mcap_log import McapLogWriter
from vaeloco.shared.runtime import ServiceRuntime
from vaeloco.shared.zenoh_time import subscribe_inbox

log = logging.getLogger("vaeloco.recorder")
FLUSH_PERIOD_S = 0.2
MAX_LAG_S = 1.0  # a SIGKILL loses at most what is queued: warn when that is more than this


def run_file_name(robot: str, now: datetime | None = None) -> str:
    now = now or datetime.now(UTC)
    return f"{robot}_{now.strftime('%Y%m%dT%H%M%S')}_{now.microsecond:06d}.mcap"


def run_recorder(runtime: ServiceRuntime, out_dir: Path, file_name: str | None = None) -> Path:
    """Record until the runtime is told to stop; returns the finished file's path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / (file_name or run_file_name(runtime.keys.robot))
    writer = McapLogWriter(path, runtime.keys.robot)
    subscriber, inbox = subscribe_inbox(runtime.session, runtime.keys.all)
    runtime.mode = "recording"
    runtime.ready()
    log.info("recording %s to %s", runtime.keys.all, path)
    last_flush = last_lag_warning = time.monotonic()

    def drain(block_s: float) -> None:
        nonlocal last_flush, last_lag_warning
        try:
            item = inbox.get(timeout=block_s)
        except queue.Empty:
            item = None
        while item is not None:
            t0 = time.perf_counter()
            writer.write(*item)
            runtime.timer.record(time.perf_counter() - t0)
            runtime.counters.add("msgs_in")
            lag_s = (time.time_ns() - item[2]) * 1e-9
            behind = lag_s > MAX_LAG_S
            runtime.mode = f"recording, {lag_s:.1f} s behind" if behind else "recording"
            if behind and time.monotonic() - last_lag_warning > 1.0:
                last_lag_warning = time.monotonic()
                log.warning("recorder %.1f s behind the traffic (a kill now loses that much)",
                            lag_s)
            try:
                item = inbox.get_nowait()
            except queue.Empty:
                item = None
        if time.monotonic() - last_flush > FLUSH_PERIOD_S:
            writer.flush()
            last_flush = time.monotonic()

    try:
        while runtime.running:
            drain(0.05)
    finally:
        subscriber.undeclare()
        drain(0.0)
        writer.close()
        log.info("wrote %d records of %d received messages to %s", writer.message_count,
                 writer.received_count, path)
        print(f"recorded {writer.received_count} messages ({writer.message_count} records) "
              f"to {path}", flush=True)
    return path


def main(robot: str, out_dir: Path, file_name: str | None = None) -> None:
    with ServiceRuntime("recorder", robot, priority="background") as runtime:
        run_recorder(runtime, out_dir, file_name)



