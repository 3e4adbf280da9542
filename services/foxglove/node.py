"""Zenoh adapter of the Foxglove bridge: ``vaeloco/<robot>/**`` to ws://127.0.0.1:8765.

Every sample becomes the records a log would hold (``shared/log_stream``: the same protobuf
channels, ``/tf``, ``/scene`` and ``/robot_description``), logged on foxglove-sdk channels that its
WebSocket server offers to any Foxglove client (Foxglove → Open connection → Foxglove WebSocket).
The Zenoh callback only enqueues; one thread encodes and logs, so a slow client never blocks the
network threads. The URDF and the fixed joints' frames are repeated once a second, so a client
that connects late still sees the robot.
"""

from __future__ import annotations

import logging
import queue
import time

import foxglove
from vaeloco.shared.log_stream import LogRecord, LogStream, LogStreamConfig
from vaeloco.shared.runtime import ServiceRuntime
from vaeloco.shared.zenoh_time import subscribe_inbox

log = logging.getLogger("vaeloco.foxglove")
DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765  # Foxglove's default for a WebSocket connection
LIVE_CONFIG = LogStreamConfig(describe_every_ticks=400)  # the URDF again every second


class FoxgloveChannels:
    """One foxglove-sdk channel per (topic, schema), made on first use."""

    def __init__(self, context: foxglove.Context) -> None:
        self._context = context
        self._channels: dict[tuple[str, str], foxglove.Channel] = {}

    def log(self, record: LogRecord) -> None:
        key = (record.topic, record.schema.name)
        channel = self._channels.get(key)
        if channel is None:
            schema = foxglove.Schema(name=record.schema.name, encoding=record.schema.encoding,
                                     data=record.schema.data)
            channel = self._channels[key] = foxglove.Channel(
                record.topic, schema=schema, message_encoding=record.message_encoding,
                context=self._context)
        channel.log(record.data, log_time=record.log_time_ns)


class FoxgloveNode:
    """Every message of the robot, in its log form, on a Foxglove WebSocket server."""

    def __init__(self, runtime: ServiceRuntime, host: str = DEFAULT_HOST,
                 port: int = DEFAULT_PORT) -> None:
        self.runtime = runtime
        self.host = host
        self._context = foxglove.Context()
        self._server = foxglove.start_server(name=f"vaeloco {runtime.keys.robot}", host=host,
                                             port=port, context=self._context)
        self._channels = FoxgloveChannels(self._context)
        self._stream = LogStream(runtime.keys.robot, LIVE_CONFIG)
        self._subscriber, self._inbox = subscribe_inbox(runtime.session, runtime.keys.all)

    def run(self) -> None:
        """Serve the robot's traffic until the runtime is told to stop."""
        runtime = self.runtime
        runtime.mode = "serving"
        runtime.ready()
        url = f"ws://{self.host}:{self._server.port}"
        log.info("Foxglove live view of %s on %s", runtime.keys.all, url)
        print(f"foxglove live view on {url}", flush=True)
        try:
            while runtime.running:
                try:
                    item = self._inbox.get(timeout=0.05)
                except queue.Empty:
                    continue
                t0 = time.perf_counter()
                for record in self._stream.records(*item):
                    self._channels.log(record)
                runtime.timer.record(time.perf_counter() - t0)
                runtime.counters.add("msgs_in")
        finally:
            self._subscriber.undeclare()
            self._server.stop()


def main(robot: str, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT) -> None:
    with ServiceRuntime("foxglove", robot, priority="background") as runtime:
        FoxgloveNode(runtime, host, port).run()
