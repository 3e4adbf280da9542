"""Zenoh adapter of the recorder: subscribe to ``vaeloco/<robot>/**``, write one MCAP per run.

The Zenoh callback only enqueues (key, payload, receive time, sender time). The main thread
writes each sample at once to the spool (``spool.py``: the payload as received, ≈ 10 µs) and
closes a chunk every ``FLUSH_PERIOD_S``, so a SIGKILL loses at most that much however busy the
machine; the converter process (``converter.py``) makes the log form from the spool file behind
it, at its own pace. On SIGINT / SIGTERM the spool is finished, the converter reaches its end and
closes the log, and the spool is removed. When the log form falls more than ``MAX_LAG_S`` behind
the traffic, the recorder says so on its stats (``mode``: "recording, log form 2.3 s behind,
spooled") and in its log.
"""

from __future__ import annotations

import logging
import queue
import time
from datetime import UTC, datetime
from pathlib import Path

from vaeloco.services.recorder.converter import start_converter
from vaeloco.services.recorder.spool import WireSpool, spool_path
from vaeloco.shared.runtime import ServiceRuntime
from vaeloco.shared.zenoh_time import subscribe_inbox

log = logging.getLogger("vaeloco.recorder")
FLUSH_PERIOD_S = 0.2  # the most a SIGKILL loses (the spool's chunk in progress)
MAX_LAG_S = 1.0  # the log form this far behind the traffic is said on the stats


def run_file_name(robot: str, now: datetime | None = None) -> str:
    now = now or datetime.now(UTC)
    return f"{robot}_{now.strftime('%Y%m%dT%H%M%S')}_{now.microsecond:06d}.mcap"


class RecorderNode:
    """Every message into one MCAP file: spooled as received, converted by a second process."""

    def __init__(self, runtime: ServiceRuntime, out_dir: Path,
                 file_name: str | None = None) -> None:
        self.runtime = runtime
        out_dir.mkdir(parents=True, exist_ok=True)
        self.path = out_dir / (file_name or run_file_name(runtime.keys.robot))
        self._spool = WireSpool(spool_path(self.path))
        self._subscriber, self._inbox = subscribe_inbox(runtime.session, runtime.keys.all)
        self._converter, self._progress = start_converter(self._spool.path, self.path,
                                                          runtime.keys.robot)
        self._last_flush = self._last_lag_warning = time.monotonic()
        self._converter_death_reported = False

    def _drain(self, block_s: float) -> None:
        """Spool what has arrived (waiting up to ``block_s`` for the first)."""
        try:
            item = self._inbox.get(timeout=block_s)
        except queue.Empty:
            item = None
        while item is not None:
            t0 = time.perf_counter()
            self._spool.write(*item)
            self.runtime.timer.record(time.perf_counter() - t0)
            self.runtime.counters.add("msgs_in")
            try:
                item = self._inbox.get_nowait()
            except queue.Empty:
                item = None
        if time.monotonic() - self._last_flush > FLUSH_PERIOD_S:
            self._spool.flush()
            self._last_flush = time.monotonic()
            self._report_lag()

    def _report_lag(self) -> None:
        if not self._converter.is_alive() and not self._converter_death_reported:
            self._converter_death_reported = True
            self.runtime.mode = "recording, spool only"
            self.runtime.report_error(
                self.runtime.keys.all, f"the log form stopped (exit code "
                f"{self._converter.exitcode}): still spooling everything to {self._spool.path}; "
                "vaeloco log recover makes the log from it")
        if self._converter_death_reported:
            return
        lag_s = self._progress.lag_s.value
        behind = lag_s > MAX_LAG_S
        self.runtime.mode = (f"recording, log form {lag_s:.1f} s behind, spooled" if behind
                             else "recording")
        if behind and time.monotonic() - self._last_lag_warning > 5.0:
            self._last_lag_warning = time.monotonic()
            log.warning("the log form is %.1f s behind the traffic (all of it is spooled)",
                        lag_s)

    def run(self) -> Path:
        """Record until the runtime is told to stop; returns the finished file's path."""
        runtime = self.runtime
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
            self._converter.join()
            if self._converter.exitcode == 0:
                self._spool.path.unlink(missing_ok=True)
            else:
                log.error("the log form stopped (exit code %s): the spool %s is kept for "
                          "vaeloco log recover", self._converter.exitcode, self._spool.path)
            received, records = self._progress.received.value, self._progress.records.value
            log.info("wrote %d records of %d received messages to %s", records, received,
                     self.path)
            print(f"recorded {received} messages ({records} records) to {self.path}",
                  flush=True)
        return self.path


def main(robot: str, out_dir: Path, file_name: str | None = None) -> None:
    with ServiceRuntime("recorder", robot, priority="realtime") as runtime:
        RecorderNode(runtime, out_dir, file_name).run()



