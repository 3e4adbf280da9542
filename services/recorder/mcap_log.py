"""Writing vaeloco messages to MCAP so that Foxglove opens and plots them without conversion.

Each message is stored as JSON with a JSON Schema (Foxglove's native pairing), one channel per
key expression and schema. A payload that is not a valid message (a rejected user request, say) is
still kept, on the same topic with the ``vaeloco.Raw`` schema, so nothing is lost. Chunks are small
and the file is flushed often, so a writer killed with SIGKILL leaves a file that
``vaeloco log recover`` can repair, losing at most the last fraction of a second.
"""

from __future__ import annotations

import base64
import json
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from mcap.writer import CompressionType, Writer

from vaeloco.shared.messages import (
    SCHEMAS,
    MessageError,
    PlannerLatent,
    decode,
    json_schema,
    to_json_obj,
)

PROFILE = ""  # no ROS profile: plain JSON channels
RAW_SCHEMA = "vaeloco.Raw"
RAW_JSON_SCHEMA = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": RAW_SCHEMA,
    "type": "object",
    "properties": {
        "payload_base64": {"type": "string"},
        "text": {"type": "string"},
        "error": {"type": "string"},
    },
}
DEFAULT_CHUNK_BYTES = 32 * 1024  # ≈ 0.05 s of a walking robot's traffic


@dataclass
class ChannelInfo:
    channel_id: int
    next_sequence: int = 0


class McapLogWriter:
    """Append vaeloco payloads to an MCAP file, one channel per (key, schema)."""

    def __init__(self, output: str | Path | IO[bytes], chunk_bytes: int = DEFAULT_CHUNK_BYTES,
                 compression: CompressionType = CompressionType.LZ4) -> None:
        if isinstance(output, str | Path):
            self.path: Path | None = Path(output)
            self._stream: IO[bytes] = open(output, "wb")  # noqa: SIM115 (closed in close())
            self._owns_stream = True
        else:
            self.path, self._stream, self._owns_stream = None, output, False
        self._writer = Writer(self._stream, chunk_size=chunk_bytes, compression=compression)
        self._writer.start(profile=PROFILE, library="vaeloco")
        self._schema_ids: dict[str, int] = {}
        self._channels: dict[tuple[str, str], ChannelInfo] = {}
        self.message_count = 0
        self.closed = False
        self._planner_recipe: str | None = None

    def _schema_id(self, name: str) -> int:
        if name not in self._schema_ids:
            schema = RAW_JSON_SCHEMA if name == RAW_SCHEMA else json_schema(SCHEMAS[name])
            self._schema_ids[name] = self._writer.register_schema(
                name=name, encoding="jsonschema", data=json.dumps(schema).encode())
        return self._schema_ids[name]

    def _channel(self, topic: str, schema: str) -> ChannelInfo:
        info = self._channels.get((topic, schema))
        if info is None:
            channel_id = self._writer.register_channel(
                topic=topic, message_encoding="json", schema_id=self._schema_id(schema),
                metadata={"vaeloco_schema": schema})
            info = self._channels[(topic, schema)] = ChannelInfo(channel_id)
        return info

    def write(self, topic: str, payload: bytes, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        """Store one received payload; invalid payloads go to the topic's raw channel."""
        try:
            msg = decode(payload)
            obj: dict[str, Any] = to_json_obj(msg)
            schema = msg.SCHEMA
            sequence = obj.get("seq")
        except MessageError as exc:
            obj = _raw_obj(payload, str(exc))
            schema, sequence = RAW_SCHEMA, None
        if schema == PlannerLatent.SCHEMA and obj["recipe"] != self._planner_recipe:
            self._record_planner(topic, obj)
        info = self._channel(topic, schema)
        if not isinstance(sequence, int) or not 0 <= sequence < 2**32:
            sequence = info.next_sequence
        info.next_sequence = sequence + 1
        self._writer.add_message(channel_id=info.channel_id, log_time=log_time_ns,
                                 data=json.dumps(obj, separators=(",", ":")).encode(),
                                 publish_time=publish_time_ns or log_time_ns, sequence=sequence)
        self.message_count += 1

    def _record_planner(self, topic: str, latent: dict[str, Any]) -> None:
        """A ``vaeloco.planner`` metadata record when the VAE planner's recipe first shows (or
        changes): which latent recipe the run's plans were decoded with."""
        self._planner_recipe = latent["recipe"]
        self._writer.add_metadata("vaeloco.planner", {
            "topic": topic, "recipe": latent["recipe"], "from_k": str(latent["k"]),
            "drive_dim": str(latent["drive_dim"]), "trot_dim": str(latent["trot_dim"]),
            "latent_size": str(len(latent["z"]))})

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


def _raw_obj(payload: bytes, error: str) -> dict[str, str]:
    try:
        text = payload.decode("utf-8")
    except UnicodeDecodeError:
        text = ""
    return {"payload_base64": base64.b64encode(payload).decode(), "text": text, "error": error}
