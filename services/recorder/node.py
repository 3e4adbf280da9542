"""Zenoh adapter of the recorder: subscribe to ``vaeloco/<robot>/**``, write one MCAP per run.

The Zenoh callback only enqueues (key, payload, receive time, sender time). The main thread
writes each sample at once to the spool (``spool.py``: the payload as received, ≈ 10 µs), so a
SIGKILL loses only its last chunk however busy the machine; a converter thread makes the log form
from the same samples at its own pace (``shared/log_stream``: decode, re-encode, 3D). On SIGINT /
SIGTERM the converter finishes, the log is closed and the spool removed. When the log form falls
more than ``MAX_LAG_S`` behind the traffic, the recorder says so on its stats (``mode``:
"recording, log form 2.3 s behind, spooled") and in its log.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from datetime import UTC, datetime
from pathlib import Path

from vaeloco.services.recorder.mcap_log import McapLogWriter
from vaeloco.services.recorder.spool import WireSpool, spool_path
from vaeloco.shared.runtime import ServiceRuntime
from vaeloco.shared.zenoh_time import Received, subscribe_inbox

log = logging.getLogger("vaeloco.recorder")
FLUSH_PERIOD_S = 0.2
MAX_LAG_S = 1.0  # the log form this far behind the traffic is said on the stats


def run_file_name(robot: str, now: datetime | None = None) -> str:
    now = now or datetime.now(UTC)
    return f"{robot}_{now.strftime('%Y%m%dT%H%M%S')}_{now.microsecond:06d}.mcap"


def run_recorder(runtime: ServiceRuntime, out_dir: Path, file_name: str | None = None) -> Path:
    """Record until the runtime is told to stop; returns the finished file's path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / (file_name or run_file_name(runtime.keys.robot))
    writer = McapLogWriter(path, runtime.keys.robot)
    spool = WireSpool(spool_path(path))
    subscriber, inbox = subscribe_inbox(runtime.session, runtime.keys.all)
    to_convert: queue.SimpleQueue[Received | None] = queue.SimpleQueue()
    converter = threading.Thread(target=_convert, args=(runtime, writer, to_convert),
                                 name="log form", daemon=True)
    converter.start()
    runtime.mode = "recording"
    runtime.ready()
    log.info("recording %s to %s (spool %s)", runtime.keys.all, path, spool.path)
    last_flush = time.monotonic()

    def drain(block_s: float) -> None:
        nonlocal last_flush
        try:
            item = inbox.get(timeout=block_s)
        except queue.Empty:
            item = None
        while item is not None:
            t0 = time.perf_counter()
            spool.write(*item)
            runtime.timer.record(time.perf_counter() - t0)
            runtime.counters.add("msgs_in")
            to_convert.put(item)
            try:
                item = inbox.get_nowait()
            except queue.Empty:
                item = None
        if time.monotonic() - last_flush > FLUSH_PERIOD_S:
            spool.flush()
            last_flush = time.monotonic()

    try:
        while runtime.running:
            drain(0.05)
    finally:
        subscriber.undeclare()
        drain(0.0)
        spool.close()
        to_convert.put(None)
        converter.join()
        writer.close()
        spool.path.unlink(missing_ok=True)
        log.info("wrote %d records of %d received messages to %s", writer.message_count,
                 writer.received_count, path)
        print(f"recorded {writer.received_count} messages ({writer.message_count} records) "
              f"to {path}", flush=True)
    return path


def _convert(runtime: ServiceRuntime, writer: McapLogWriter,
             to_convert: queue.SimpleQueue[Received | None]) -> None:
    """The converter thread: the log form of every spooled sample, until told to stop."""
    last_flush = last_lag_warning = time.monotonic()
    while (item := to_convert.get()) is not None:
        writer.write(*item)
        lag_s = (time.time_ns() - item[2]) * 1e-9
        behind = lag_s > MAX_LAG_S
        runtime.mode = (f"recording, log form {lag_s:.1f} s behind, spooled" if behind
                        else "recording")
        if behind and time.monotonic() - last_lag_warning > 5.0:
            last_lag_warning = time.monotonic()
            log.warning("the log form is %.1f s behind the traffic (all of it is spooled)",
                        lag_s)
        if time.monotonic() - last_flush > FLUSH_PERIOD_S:
            writer.flush()
            last_flush = time.monotonic()


def main(robot: str, out_dir: Path, file_name: str | None = None) -> None:
    with ServiceRuntime("recorder", robot, priority="background") as runtime:
        run_recorder(runtime, out_dir, file_name)



