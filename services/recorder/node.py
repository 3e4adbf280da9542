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


class RecorderNode:
    """Every message into one MCAP file: spooled as received, converted by a second thread."""

    def __init__(self, runtime: ServiceRuntime, out_dir: Path,
                 file_name: str | None = None) -> None:
        self.runtime = runtime
        out_dir.mkdir(parents=True, exist_ok=True)
        self.path = out_dir / (file_name or run_file_name(runtime.keys.robot))
        self._writer = McapLogWriter(self.path, runtime.keys.robot)
        self._spool = WireSpool(spool_path(self.path))
        self._subscriber, self._inbox = subscribe_inbox(runtime.session, runtime.keys.all)
        self._to_convert: queue.SimpleQueue[Received | None] = queue.SimpleQueue()
        self._converter = threading.Thread(target=_convert,
                                           args=(runtime, self._writer, self._to_convert),
                                           name="log form", daemon=True)
        self._last_flush = time.monotonic()

    def _drain(self, block_s: float) -> None:
        """Spool what has arrived (waiting up to ``block_s`` for the first) and queue it for
        the log form."""
        try:
            item = self._inbox.get(timeout=block_s)
        except queue.Empty:
            item = None
        while item is not None:
            t0 = time.perf_counter()
            self._spool.write(*item)
            self.runtime.timer.record(time.perf_counter() - t0)
            self.runtime.counters.add("msgs_in")
            self._to_convert.put(item)
            try:
                item = self._inbox.get_nowait()
            except queue.Empty:
                item = None
        if time.monotonic() - self._last_flush > FLUSH_PERIOD_S:
            self._spool.flush()
            self._last_flush = time.monotonic()

    def run(self) -> Path:
        """Record until the runtime is told to stop; returns the finished file's path."""
        runtime, writer = self.runtime, self._writer
        self._converter.start()
        runtime.mode = "recording"
        runtime.ready()
        log.info("recording %s to %s (spool %s)", runtime.keys.all, self.path, self._spool.path)
        try:
            while runtime.running:
                self._drain(0.05)
        finally:
            self._subscriber.undeclare()
            self._drain(0.0)
            self._spool.close()
            self._to_convert.put(None)
            self._converter.join()
            writer.close()
            self._spool.path.unlink(missing_ok=True)
            log.info("wrote %d records of %d received messages to %s", writer.message_count,
                     writer.received_count, self.path)
            print(f"recorded {writer.received_count} messages ({writer.message_count} records) "
                  f"to {self.path}", flush=True)
        return self.path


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
        RecorderNode(runtime, out_dir, file_name).run()



