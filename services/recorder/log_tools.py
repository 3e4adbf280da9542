"""``vaeloco log info`` and ``vaeloco log recover``: what a run's MCAP holds, and repairing one."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from vaeloco.services.recorder.mcap_log import McapLogWriter
from vaeloco.services.recorder.spool import SPOOL_SUFFIX, replay, spool_path


@dataclass
class ChannelSummary:
    topic: str
    schema: str
    count: int = 0
    first_ns: int = 0
    last_ns: int = 0
    sequence_gaps: int = 0  # messages missing between consecutive sequence numbers
    out_of_order: int = 0  # sequence numbers that went backwards
    _last_sequence: int | None = field(default=None, repr=False)

    @property
    def rate_hz(self) -> float:
        span_s = (self.last_ns - self.first_ns) * 1e-9
        return (self.count - 1) / span_s if self.count > 1 and span_s > 0 else 0.0

    def add(self, log_time_ns: int, sequence: int) -> None:
        if self.count == 0:
            self.first_ns = log_time_ns
        self.first_ns = min(self.first_ns, log_time_ns)
        self.last_ns = max(self.last_ns, log_time_ns)
        self.count += 1
        if self._last_sequence is not None:
            if sequence > self._last_sequence + 1:
                self.sequence_gaps += sequence - self._last_sequence - 1
            elif sequence <= self._last_sequence:
                self.out_of_order += 1
        self._last_sequence = sequence


def summarize(path: str | Path) -> list[ChannelSummary]:
    """Per-channel counts, rates and sequence gaps of an MCAP file, in file order."""
    summaries: dict[int, ChannelSummary] = {}
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            summary = summaries.get(channel.id)
            if summary is None:
                name = schema.name if schema is not None else ""
                summary = summaries[channel.id] = ChannelSummary(channel.topic, name)
            summary.add(message.log_time, message.sequence)
    return sorted(summaries.values(), key=lambda s: s.topic)


def format_summary(path: str | Path, summaries: list[ChannelSummary]) -> str:
    lines = [f"{path}"]
    header = f"{'topic':<44} {'schema':<24} {'count':>8} {'rate Hz':>9} {'gaps':>6} {'reord':>6}"
    lines += [header, "-" * len(header)]
    for s in summaries:
        lines.append(f"{s.topic:<44} {s.schema:<24} {s.count:>8} {s.rate_hz:>9.1f} "
                     f"{s.sequence_gaps:>6} {s.out_of_order:>6}")
    total = sum(s.count for s in summaries)
    if summaries:
        span_s = (max(s.last_ns for s in summaries) - min(s.first_ns for s in summaries)) * 1e-9
        lines.append(f"{len(summaries)} channels, {total} messages over {span_s:.2f} s")
    return "\n".join(lines)


def summary_json(summaries: list[ChannelSummary]) -> str:
    return json.dumps([{"topic": s.topic, "schema": s.schema, "count": s.count,
                        "rate_hz": s.rate_hz, "sequence_gaps": s.sequence_gaps,
                        "out_of_order": s.out_of_order} for s in summaries], indent=2)


@dataclass
class RecoveryReport:
    messages: int
    channels: int
    truncated: bool  # the input ended inside a record (a killed writer)
    reason: str


def recover(src: str | Path, dst: str | Path) -> RecoveryReport:
    """A finished log from a killed recorder's files: its spool (``<run>.wire.mcap``, given or
    found beside ``src``) converted to the log form, else every complete record of ``src``."""
    src = Path(src)
    spool = src if src.name.endswith(SPOOL_SUFFIX) else spool_path(src)
    if spool.exists():
        return _convert_spool(spool, Path(dst))
    return _copy_records(src, dst)


def _convert_spool(spool: Path, dst: Path) -> RecoveryReport:
    items, truncated, reason = replay(spool)
    robots = {key.split("/")[1] for key, *_ in items if key.count("/") >= 3}
    if len(robots) != 1:
        raise ValueError(f"{spool}: expected one robot's keys, found {sorted(robots)}")
    writer = McapLogWriter(dst, robots.pop())
    for item in items:
        writer.write(*item)
    writer.close()
    return RecoveryReport(writer.message_count, len({key for key, *_ in items}), truncated,
                          f"from the spool {spool.name}: {reason}")


def _copy_records(src: str | Path, dst: str | Path) -> RecoveryReport:
    """Copy every complete record of a possibly truncated MCAP into a new, finished file."""
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    new_schema: dict[int, int] = {}
    new_channel: dict[int, int] = {}
    count, truncated, reason = 0, False, "input ended cleanly"
    with open(src, "rb") as stream, open(dst, "wb") as out:
        writer = Writer(out, compression=CompressionType.ZSTD)
        writer.start(profile="", library="vaeloco log recover")
        try:
            for record in StreamReader(stream, skip_magic=False).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    channel = channels.get(record.channel_id)
                    if channel is None:
                        continue
                    if channel.id not in new_channel:
                        schema_id = 0
                        if channel.schema_id in schemas:
                            if channel.schema_id not in new_schema:
                                s = schemas[channel.schema_id]
                                new_schema[s.id] = writer.register_schema(s.name, s.encoding,
                                                                          s.data)
                            schema_id = new_schema[channel.schema_id]
                        new_channel[channel.id] = writer.register_channel(
                            channel.topic, channel.message_encoding, schema_id,
                            dict(channel.metadata))
                    writer.add_message(new_channel[channel.id], record.log_time, record.data,
                                       record.publish_time, record.sequence)
                    count += 1
        except (McapError, EOFError, ValueError, OSError) as exc:
            truncated, reason = True, f"{type(exc).__name__}: {exc}"
        writer.finish()
    return RecoveryReport(count, len(new_channel), truncated, reason)
