"""Reading a run's MCAP log into per-channel tables: ``vaeloco.log.load(path)``.

    >>> from vaeloco import log
    >>> run = log.load("runs/anymal_b_20261218T101500_000000.mcap")
    >>> state = run["sim/state"]               # the robot's own keys by their short name
    >>> state.t_s                              # robot time [s] of each message, (N,)
    >>> state["q"].shape                       # (N, 12) joint angles [rad]
    >>> run["operator/gait"].frame()           # a pandas DataFrame, one column per value

Every channel becomes a :class:`Channel`: the log, publish and robot times of its messages and
one numpy array per field (scalars (N,), arrays (N, n), a nested message's fields as
``gait.swing_s``, timestamps as seconds). Messages are decoded from the schemas stored in the
file itself (protobuf descriptors, or JSON for logs written before the protobuf log form), so a
log reads back without the code that wrote it. ``export_parquet`` writes one Parquet file per
channel.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from google.protobuf.descriptor import FieldDescriptor
from google.protobuf.message import Message as ProtoMessage
from mcap.exceptions import McapError
from mcap.reader import make_reader

from vaeloco.shared.clock import TICK_S
from vaeloco.shared.episodes import STATE_ARRAYS, Episode
from vaeloco.shared.log_schema import message_class_from_descriptors

_TIMESTAMP_NAME = "google.protobuf.Timestamp"


@dataclass
class Channel:
    """The messages of one topic (and schema) as columns."""

    topic: str
    schema: str
    log_time_ns: np.ndarray  # (N,) when the recorder received each message
    publish_time_ns: np.ndarray  # (N,) when its sender put it
    sequence: np.ndarray  # (N,)
    fields: dict[str, np.ndarray]

    def __len__(self) -> int:
        return int(self.log_time_ns.shape[0])

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.fields[name]
        except KeyError:
            raise KeyError(f"{self.topic} has no field {name!r}; it has "
                           f"{sorted(self.fields)}") from None

    @property
    def t_s(self) -> np.ndarray:
        """Robot time [s]: the message's ``timestamp``, else its tick ``k`` × the control tick."""
        if "timestamp" in self.fields:
            return self.fields["timestamp"]
        if "t" in self.fields:
            return self.fields["t"]
        if "k" in self.fields:
            return self.fields["k"] * TICK_S
        raise KeyError(f"{self.topic} carries no robot time (no timestamp, t or k)")

    def rows(self) -> list[dict[str, Any]]:
        """One dict per message (field name → value), for code that walks messages."""
        names = list(self.fields)
        return [{name: self.fields[name][i] for name in names} for i in range(len(self))]

    def frame(self) -> Any:
        """A pandas DataFrame: log/publish time [s], robot time if any, one column per value
        (array fields expanded as ``q[0]`` … ``q[11]``)."""
        import pandas as pd

        columns: dict[str, Any] = {"log_time_s": self.log_time_ns * 1e-9,
                                   "publish_time_s": self.publish_time_ns * 1e-9,
                                   "sequence": self.sequence}
        for name, values in self.fields.items():
            if values.dtype == object or values.ndim == 1:
                columns[name] = values
            else:
                flat = values.reshape(len(values), -1)
                columns.update({f"{name}[{i}]": flat[:, i] for i in range(flat.shape[1])})
        return pd.DataFrame(columns)


@dataclass
class Log:
    """A whole log: its channels by topic, its metadata records by name."""

    path: Path
    channels: dict[str, Channel]
    metadata: dict[str, list[dict[str, str]]] = field(default_factory=dict)

    @property
    def robot(self) -> str | None:
        """The robot whose keys the log holds (``vaeloco/<robot>/...``), None if none."""
        robots = {topic.split("/")[1] for topic in self.channels
                  if topic.startswith("vaeloco/") and topic.count("/") >= 3}
        if len(robots) > 1:
            raise ValueError(f"{self.path.name} holds several robots: {sorted(robots)}")
        return robots.pop() if robots else None

    def topic(self, name: str) -> str:
        """The full topic of ``name``: itself, or ``vaeloco/<robot>/<name>``."""
        if name in self.channels:
            return name
        full = f"vaeloco/{self.robot}/{name}"
        if full in self.channels:
            return full
        raise KeyError(f"{self.path.name} has no channel {name!r}; it has {sorted(self.channels)}")

    def __getitem__(self, name: str) -> Channel:
        return self.channels[self.topic(name)]

    def __contains__(self, name: str) -> bool:
        try:
            self.topic(name)
        except KeyError:
            return False
        return True

    def states(self) -> Episode:
        """The robot's measured states as episode arrays (the dataset's form)."""
        return episode_of(self["sim/state"], source=str(self.path))


def episode_of(channel: Channel, **meta: Any) -> Episode:
    """A RobotState channel as an :class:`~vaeloco.shared.episodes.Episode`."""
    arrays = {name: np.asarray(channel[name], dtype=np.float64) for name in STATE_ARRAYS}
    arrays["k"] = np.asarray(channel["k"], dtype=np.int64)
    arrays["t"] = np.asarray(channel.t_s, dtype=np.float64)
    return Episode(arrays, {"topic": channel.topic, **meta})


class _Columns:
    """Values of one channel, collected message by message."""

    def __init__(self) -> None:
        self.log_ns: list[int] = []
        self.publish_ns: list[int] = []
        self.sequence: list[int] = []
        self.values: dict[str, list[Any]] = {}

    def add(self, log_ns: int, publish_ns: int, sequence: int, row: dict[str, Any]) -> None:
        n = len(self.log_ns)
        for name, value in row.items():
            column = self.values.get(name)
            if column is None:
                column = self.values[name] = [None] * n
            column.append(value)
        for column in self.values.values():
            if len(column) == n:
                column.append(None)  # absent in this message (an optional field)
        self.log_ns.append(log_ns)
        self.publish_ns.append(publish_ns)
        self.sequence.append(sequence)

    def channel(self, topic: str, schema: str) -> Channel:
        return Channel(topic, schema, np.asarray(self.log_ns, dtype=np.int64),
                       np.asarray(self.publish_ns, dtype=np.int64),
                       np.asarray(self.sequence, dtype=np.int64),
                       {name: _stack(values) for name, values in self.values.items()})


def _stack(values: list[Any]) -> np.ndarray:
    if all(isinstance(v, bool) for v in values):
        return np.asarray(values, dtype=bool)
    if all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        return np.asarray(values, dtype=np.int64)
    if all(v is None or isinstance(v, int | float) and not isinstance(v, bool) for v in values):
        return np.asarray([np.nan if v is None else v for v in values], dtype=np.float64)
    if all(isinstance(v, list) for v in values) and len({len(v) for v in values}) == 1:
        try:
            return np.asarray(values, dtype=np.float64)
        except (TypeError, ValueError):
            pass
    out = np.empty(len(values), dtype=object)
    out[:] = values
    return out


def _protobuf_row(pb: ProtoMessage, prefix: str = "") -> dict[str, Any]:
    row: dict[str, Any] = {}
    for descriptor in pb.DESCRIPTOR.fields:
        name = prefix + descriptor.name
        if descriptor.has_presence and not pb.HasField(descriptor.name):
            continue
        value = getattr(pb, descriptor.name)
        if descriptor.type == FieldDescriptor.TYPE_MESSAGE:
            if descriptor.message_type.full_name == _TIMESTAMP_NAME:
                row[name] = value.seconds + value.nanos * 1e-9
            elif not descriptor.is_repeated:
                row.update(_protobuf_row(value, name + "."))
            else:
                row[name] = [_protobuf_dict(item) for item in value]
        elif descriptor.is_repeated:
            row[name] = list(value)
        else:
            row[name] = value
    return row


def _protobuf_dict(pb: ProtoMessage) -> dict[str, Any]:
    """A nested message as a nested dict (the items of a repeated message field)."""
    out: dict[str, Any] = {}
    for descriptor in pb.DESCRIPTOR.fields:
        value = getattr(pb, descriptor.name)
        if descriptor.type == FieldDescriptor.TYPE_MESSAGE:
            if descriptor.message_type.full_name == _TIMESTAMP_NAME:
                out[descriptor.name] = value.seconds + value.nanos * 1e-9
            elif descriptor.is_repeated:
                out[descriptor.name] = [_protobuf_dict(item) for item in value]
            else:
                out[descriptor.name] = _protobuf_dict(value)
        elif descriptor.is_repeated:
            out[descriptor.name] = list(value)
        else:
            out[descriptor.name] = value
    return out


def _json_row(obj: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    row: dict[str, Any] = {}
    for key, value in obj.items():
        name = prefix + key
        if isinstance(value, dict) and set(value) == {"sec", "nsec"}:
            row[name] = value["sec"] + value["nsec"] * 1e-9
        elif isinstance(value, dict):
            row.update(_json_row(value, name + "."))
        elif isinstance(value, list) and value and isinstance(value[0], list):
            row[name] = [x for inner in value for x in inner]  # nested (old logs): row-major
        else:
            row[name] = value
    return row


def load(path: str | Path, topics: list[str] | None = None) -> Log:
    """Read an MCAP log; ``topics`` (full or short names, e.g. ``"sim/state"``) limits what is
    decoded. Raises ``ValueError`` for a file that is not a readable MCAP (``vaeloco log
    recover`` repairs a truncated one)."""
    path = Path(path)
    columns: dict[tuple[str, str], _Columns] = {}
    classes: dict[int, type[ProtoMessage]] = {}
    metadata: dict[str, list[dict[str, str]]] = {}
    wanted = None if topics is None else [re.escape(t) for t in topics]
    pattern = None if wanted is None else re.compile(rf"^(vaeloco/[^/]+/)?({'|'.join(wanted)})$")
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        try:
            for schema, channel, message in reader.iter_messages(log_time_order=True):
                if pattern is not None and not pattern.match(channel.topic):
                    continue
                schema_name = schema.name if schema is not None else ""
                if channel.message_encoding == "protobuf":
                    cls = classes.get(schema.id)
                    if cls is None:
                        cls = classes[schema.id] = message_class_from_descriptors(schema.name,
                                                                                 schema.data)
                    row = _protobuf_row(cls.FromString(message.data))
                elif channel.message_encoding == "json":
                    row = _json_row(json.loads(message.data))
                else:
                    row = {"data": message.data}
                key = (channel.topic, schema_name)
                if key not in columns:
                    columns[key] = _Columns()
                columns[key].add(message.log_time, message.publish_time, message.sequence, row)
            for record in reader.iter_metadata():
                metadata.setdefault(record.name, []).append(dict(record.metadata))
        except (McapError, EOFError) as exc:
            raise ValueError(f"{path}: not a readable MCAP log ({type(exc).__name__}: {exc}); "
                             "`vaeloco log recover` repairs a truncated one") from exc
    channels: dict[str, Channel] = {}
    for (topic, schema_name), cols in columns.items():
        name = topic if topic not in channels else f"{topic}#{schema_name}"
        channels[name] = cols.channel(topic, schema_name)
    return Log(path, channels, metadata)


def export_parquet(log: Log, out_dir: str | Path) -> list[Path]:
    """One Parquet file per channel (``sim_state.parquet`` for ``vaeloco/<robot>/sim/state``)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    prefix = f"vaeloco/{log.robot}/"
    for topic, channel in sorted(log.channels.items()):
        short = topic.removeprefix(prefix).strip("/")
        name = re.sub(r"[^A-Za-z0-9_.-]+", "_", short) or "channel"
        frame = channel.frame()
        for column in frame.columns:
            if frame[column].dtype == object:
                frame[column] = frame[column].map(_parquet_cell)
        path = out_dir / f"{name}.parquet"
        frame.to_parquet(path, index=False)
        written.append(path)
    return written


def _parquet_cell(value: Any) -> Any:
    if isinstance(value, bytes | str) or value is None:
        return value
    return json.dumps(value, default=float)
