"""The recorder's spool: every received payload as it came, written at once, so a killed
recorder loses at most a fraction of a second however far behind its log form is.

The spool is an MCAP file beside the log (``<run>.wire.mcap``), one channel per key, each message
the payload exactly as received (``vaeloco-wire``: msgpack, or a user's JSON), its receive time as
log time and the sender's clock as publish time. Writing one costs ≈ 10 µs (no decoding), so it
keeps up even when the recorder gets little CPU; the log form is made from it at its own pace and
the spool is removed once the log is finished. ``vaeloco log recover`` turns a killed recorder's
spool into the log.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from pathlib import Path

from mcap.exceptions import McapError
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, IndexType, Writer

WIRE_ENCODING = "vaeloco-wire"
SPOOL_SUFFIX = ".wire.mcap"
# A chunk closes at this size or at the recorder's next flush (every 0.2 s), whichever is first:
# a SIGKILL loses at most the chunk in progress.
SPOOL_CHUNK_BYTES = 256 * 1024


def spool_path(log_path: Path) -> Path:
    """The spool that belongs to the log ``log_path``."""
    return log_path.with_name(log_path.name.removesuffix(".mcap") + SPOOL_SUFFIX)


class WireSpool:
    """Appends received payloads, unchanged, to a crash-tolerant MCAP file."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._stream = open(path, "wb")  # noqa: SIM115 (closed in close())
        self._writer = Writer(self._stream, chunk_size=SPOOL_CHUNK_BYTES,
                              compression=CompressionType.LZ4, index_types=IndexType.CHUNK)
        self._writer.start(profile="", library="vaeloco spool")
        self._channels: dict[str, int] = {}
        self._count = 0

    def write(self, key: str, payload: bytes, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        channel = self._channels.get(key)
        if channel is None:
            channel = self._channels[key] = self._writer.register_channel(
                topic=key, message_encoding=WIRE_ENCODING, schema_id=0)
        self._writer.add_message(channel_id=channel, log_time=log_time_ns, data=payload,
                                 publish_time=publish_time_ns or log_time_ns,
                                 sequence=self._count % 2**32)
        self._count += 1

    def flush(self) -> None:
        """Close the chunk in progress and hand everything to the OS: what a SIGKILL after
        this call can lose is only what arrives later."""
        self._writer.flush()

    def close(self) -> None:
        self._writer.finish()
        self._stream.close()


class _GrowingFile:
    """A file another process is still appending to, read as if it were whole: at its end a
    read waits for more, until ``writer_alive()`` turns false (then the file has ended)."""

    def __init__(self, path: Path, writer_alive: Callable[[], bool], poll_s: float) -> None:
        self._file = open(path, "rb")  # noqa: SIM115 (closed in close())
        self._writer_alive = writer_alive
        self._poll_s = poll_s

    def read(self, size: int = -1) -> bytes:
        if size < 0:
            raise ValueError("a growing file is read in sized pieces")
        data = self._file.read(size)
        while len(data) < size:
            alive = self._writer_alive()  # asked before the read, so nothing written is missed
            more = self._file.read(size - len(data))
            data += more
            if not more:
                if not alive:
                    return b""  # the writer died inside this record: it never ends
                time.sleep(self._poll_s)
        return data

    def close(self) -> None:
        self._file.close()


def follow(path: Path, writer_alive: Callable[[], bool],
           poll_s: float = 0.05) -> Iterator[tuple[str, bytes, int, int]]:
    """Every record of a spool as its writer adds them, as (key, payload, log time, publish
    time): until the writer finishes the file (its footer), or dies (``writer_alive()`` false
    and no more bytes; the chunk it was writing is lost)."""
    stream = _GrowingFile(path, writer_alive, poll_s)
    channels: dict[int, str] = {}
    try:
        for record in StreamReader(stream, skip_magic=False).records:  # type: ignore[arg-type]
            if isinstance(record, Channel):
                channels[record.id] = record.topic
            elif isinstance(record, Message) and record.channel_id in channels:
                yield (channels[record.channel_id], record.data, record.log_time,
                       record.publish_time)
    except (McapError, EOFError, ValueError, OSError):
        if writer_alive():
            raise
    finally:
        stream.close()


def replay(path: Path) -> tuple[list[tuple[str, bytes, int, int]], bool, str]:
    """Every complete record of a (possibly truncated) spool as (key, payload, log time,
    publish time), in order; whether the file was truncated, and why."""
    items: list[tuple[str, bytes, int, int]] = []
    channels: dict[int, str] = {}
    truncated, reason = False, "input ended cleanly"
    with open(path, "rb") as stream:
        try:
            for record in StreamReader(stream, skip_magic=False).records:
                if isinstance(record, Channel):
                    channels[record.id] = record.topic
                elif isinstance(record, Message) and record.channel_id in channels:
                    items.append((channels[record.channel_id], record.data, record.log_time,
                                  record.publish_time))
        except (McapError, EOFError, ValueError, OSError) as exc:
            truncated, reason = True, f"{type(exc).__name__}: {exc}"
    return items, truncated, reason
