"""Writing a robot's traffic to MCAP, in the form Foxglove opens whole (see ``shared/log_stream``).

Every message is stored in its protobuf log form with its schema's descriptors, one channel per
topic and schema, with the receive time as log time and the sender's Zenoh timestamp as publish
time; a payload that is not a valid message is kept on its topic as ``vaeloco.Raw``, so nothing is
lost. Chunks are zstd-compressed (the Foxglove writers' default) and small enough to be written
out several times a second, so a writer killed with SIGKILL leaves a file that ``vaeloco log
recover`` repairs, losing only the chunk in progress.
"""

from __future__ import annotations

from pathlib import Path
from typing import IO

from mcap.writer import CompressionType, IndexType, Writer

from vaeloco.shared.log_stream import LogRecord, LogStream, LogStreamConfig

PROFILE = ""  # no ROS profile: protobuf and JSON channels
# ≈ 0.3 s of a walking robot's traffic (≈ 400 KB/s before compression): a killed recorder loses
# less than that, and zstd still sees enough repetition to compress well.
DEFAULT_CHUNK_BYTES = 128 * 1024
# Chunk, schema, channel and metadata indexes, but no per-message index inside each chunk: it is
# 16 uncompressed bytes a message (10 % of a walking log) and readers (Foxglove included) seek by
# chunk and decompress it anyway.
INDEXES = IndexType.ALL & ~IndexType.MESSAGE


class McapLogWriter:
    """Append one robot's received payloads to an MCAP file."""

    def __init__(self, output: str | Path | IO[bytes], robot: str,
                 chunk_bytes: int = DEFAULT_CHUNK_BYTES,
                 compression: CompressionType = CompressionType.ZSTD,
                 config: LogStreamConfig | None = None) -> None:
        if isinstance(output, str | Path):
            self.path: Path | None = Path(output)
            self._stream: IO[bytes] = open(output, "wb")  # noqa: SIM115 (closed in close())
            self._owns_stream = True
        else:
            self.path, self._stream, self._owns_stream = None, output, False
        self.log_stream = LogStream(robot, config)
        self._writer = Writer(self._stream, chunk_size=chunk_bytes, compression=compression,
                              index_types=INDEXES)
        self._writer.start(profile=PROFILE, library="vaeloco")
        self._schema_ids: dict[str, int] = {}
        self._channel_ids: dict[tuple[str, str], int] = {}
        self.message_count = 0  # records written (a plan makes one or two, a state up to three)
        self.received_count = 0  # payloads handed to write()
        self.closed = False

    def write(self, topic: str, payload: bytes, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        """Store one received payload (and what it implies: plan row and horizon, 3D frames)."""
        self.received_count += 1
        for record in self.log_stream.records(topic, payload, log_time_ns, publish_time_ns):
            self._add(record)
        while self.log_stream.metadata:
            name, data = self.log_stream.metadata.pop(0)
            self._writer.add_metadata(name, data)

    def _add(self, record: LogRecord) -> None:
        schema = record.schema
        if schema.name not in self._schema_ids:
            self._schema_ids[schema.name] = self._writer.register_schema(
                name=schema.name, encoding=schema.encoding, data=schema.data)
        channel_key = (record.topic, schema.name)
        channel_id = self._channel_ids.get(channel_key)
        if channel_id is None:
            channel_id = self._channel_ids[channel_key] = self._writer.register_channel(
                topic=record.topic, message_encoding=record.message_encoding,
                schema_id=self._schema_ids[schema.name])
        self._writer.add_message(channel_id=channel_id, log_time=record.log_time_ns,
                                 data=record.data, publish_time=record.publish_time_ns,
                                 sequence=record.sequence)
        self.message_count += 1

    def flush(self) -> None:
        self._stream.flush()

    def close(self) -> None:
        if self.closed:
            return
        self._writer.finish()
        self._stream.flush()
        if self._owns_stream:
            self._stream.close()
        self.closed = True
