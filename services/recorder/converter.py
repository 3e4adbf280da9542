"""The recorder's converter: a second process that makes the log form of the spool as it grows.

The recorder's own process only spools what arrives (≈ 10 µs a message). Decoding, re-encoding
and the 3D frames (``shared/log_stream``, ≈ 0.3 ms of CPU per robot-millisecond's traffic) run
here, in the background (nice +10), reading the spool file behind its writer. Being another
process, it cannot hold the recorder's interpreter lock: however starved it is, the spool keeps
up, and a SIGKILL of the recorder loses only what was not spooled yet. It ends at the spool's
footer (a clean stop) or when the recorder dies; then it finishes the log from every complete
spooled chunk and leaves the spool in place for ``vaeloco log recover``.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import time
from ctypes import c_double, c_longlong
from dataclasses import dataclass
from pathlib import Path

from vaeloco.services.recorder.mcap_log import McapLogWriter
from vaeloco.services.recorder.spool import follow
from vaeloco.shared.runtime import BACKGROUND_NICE

FLUSH_PERIOD_S = 0.2


@dataclass
class ConverterProgress:
    """What the converter shares with the recorder, updated as it goes."""

    lag_s: c_double  # receive time of the last converted sample → now
    received: c_longlong  # payloads converted
    records: c_longlong  # log records written (a plan makes one or two, a state up to three)

    @classmethod
    def new(cls, context: multiprocessing.context.BaseContext) -> ConverterProgress:
        """Lock-free shared numbers: one writer (the converter), one reader (the recorder)."""
        return cls(context.RawValue(c_double, 0.0), context.RawValue(c_longlong, 0),
                   context.RawValue(c_longlong, 0))


def convert(spool: Path, log_path: Path, robot: str, recorder_pid: int,
            progress: ConverterProgress) -> None:
    """Convert ``spool`` into the log at ``log_path`` while the recorder writes it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the recorder decides when the spool ends
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    with contextlib.suppress(AttributeError, OSError):  # the real-time class is the spool's
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    os.nice(BACKGROUND_NICE)  # yields the CPU to the control loop and to the spool
    writer = McapLogWriter(log_path, robot)
    last_flush = time.monotonic()
    try:
        for key, payload, log_time_ns, publish_time_ns in follow(
                spool, writer_alive=lambda: os.getppid() == recorder_pid):
            writer.write(key, payload, log_time_ns, publish_time_ns)
            progress.lag_s.value = (time.time_ns() - log_time_ns) * 1e-9
            if time.monotonic() - last_flush > FLUSH_PERIOD_S:
                writer.flush()
                progress.received.value = writer.received_count
                progress.records.value = writer.message_count
                last_flush = time.monotonic()
    finally:
        writer.close()
        progress.received.value = writer.received_count
        progress.records.value = writer.message_count
        progress.lag_s.value = 0.0


def start_converter(spool: Path, log_path: Path,
                    robot: str) -> tuple[multiprocessing.process.BaseProcess, ConverterProgress]:
    """Start the converter process for a spool this process has just opened."""
    context = multiprocessing.get_context("spawn")  # no fork of a process holding a Zenoh session
    progress = ConverterProgress.new(context)
    process = context.Process(target=convert, name="vaeloco recorder log form",
                              args=(spool, log_path, robot, os.getpid(), progress), daemon=False)
    process.start()
    return process, progress
