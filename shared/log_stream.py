"""From received Zenoh payloads to log records: what the recorder writes and the live view sends.

One :class:`LogStream` per robot turns each ``(key, payload, receive time, sender time)`` into
the records of its log (pure: no I/O, the same for the MCAP recorder and the Foxglove bridge):

- a valid message on its key in its protobuf log form (:mod:`vaeloco.shared.log_schema`);
- ``planner/plan``: every plan as a ``vaeloco.PlanTick`` (tick, source, the planned contacts of
  that tick, the gait: the plan's timing and coverage at 400 Hz, a few bytes) and the whole
  horizon on ``planner/plan/horizon`` every ``horizon_every_ticks`` (10 Hz). The horizon is 65
  floats a row for 20 rows: at 400 Hz it would be 90 % of the log, and what the WBC made of it
  each tick is in ``wbc/command``, kept whole;
- ``operator/gait/set``: the user's partial request (JSON or msgpack) as ``vaeloco.GaitRequest``;
- anything that is not a valid message as ``vaeloco.Raw`` on the same key, with the reason;
- ``/gait/phases``: each measured swing (per leg, ≥ ``MIN_SWING_S``) and full-support phase as
  it ends, from the recorded contact flags (``vaeloco.GaitPhase``), to plot against the command;
- the robot in 3D: ``/robot_description`` (the URDF, once), ``/tf`` (``foxglove.FrameTransforms``
  of each ``tf_every_ticks``-th state, 50 Hz, the fixed joints once a second) and ``/scene``
  (``foxglove.SceneUpdate``: feet and ground reactions at 25 Hz, the planned foot paths with
  each logged horizon).

Decimation counts robot ticks (``k``), so a log is the same whichever machine recorded it.
Each record carries the MCAP sequence: the message's own ``seq`` where it has one (one counter per
sender), else a per-topic counter (also for the decimated horizon, whose gaps are by design).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

from vaeloco.shared.clock import CONTROL_RATE_HZ
from vaeloco.shared.keys import Keys
from vaeloco.shared.log_schema import (
    GAIT_PHASE_SCHEMA,
    GAIT_REQUEST_SCHEMA,
    PLAN_TICK_SCHEMA,
    RAW_SCHEMA,
    LogCodec,
    LogSchema,
)
from vaeloco.shared.messages import (
    GaitParams,
    MessageError,
    Plan,
    PlannerLatent,
    RobotState,
    decode,
    decode_patch,
)
from vaeloco.shared.robot_scene import RobotScene
from vaeloco.shared.robots import LEGS, NUM_LEGS

ROBOT_DESCRIPTION_TOPIC = "/robot_description"
TF_TOPIC = "/tf"
SCENE_TOPIC = "/scene"
HORIZON_SUFFIX = "/horizon"
GAIT_PHASES_TOPIC = "/gait/phases"
MIN_SWING_S = 0.05  # shorter lift-offs are contact chatter, not steps
# Foxglove's URDF layer reads a topic of this schema (a message with one string field `data`).
ROBOT_DESCRIPTION_SCHEMA = LogSchema(
    "std_msgs/String", "jsonschema",
    json.dumps({"type": "object", "properties": {"data": {"type": "string"}},
                "required": ["data"]}).encode())


@dataclass(frozen=True)
class LogRecord:
    """One message of a log: where, in which schema and encoding, with its times."""

    topic: str
    schema: LogSchema
    message_encoding: str  # "protobuf" or "json"
    data: bytes
    log_time_ns: int  # when it was received
    publish_time_ns: int  # when its sender put it (the sender's clock)
    sequence: int


@dataclass(frozen=True)
class LogStreamConfig:
    with_scene: bool = True  # the 3D topics (robot description, frames, scene)
    horizon_every_ticks: int = round(CONTROL_RATE_HZ / 10)  # full plan horizon at 10 Hz
    tf_every_ticks: int = round(CONTROL_RATE_HZ / 50)  # frame transforms at 50 Hz
    scene_every_ticks: int = round(CONTROL_RATE_HZ / 25)  # feet and their forces at 25 Hz
    fixed_tf_every_ticks: int = round(CONTROL_RATE_HZ)  # the fixed joints' frames at 1 Hz
    describe_every_ticks: int | None = None  # the URDF again every so many states (None: once)


@dataclass
class _Counters:
    next_sequence: dict[str, int] = field(default_factory=dict)

    def take(self, topic: str, own: Any = None) -> int:
        if isinstance(own, int) and 0 <= own < 2**32:
            self.next_sequence[topic] = own + 1
            return own
        sequence = self.next_sequence.get(topic, 0)
        self.next_sequence[topic] = sequence + 1
        return sequence


class PhaseMeter:
    """Measured swing and full-support phases from a contact stream, as they end."""

    def __init__(self) -> None:
        self._lift_off_s: list[float | None] = [None] * NUM_LEGS
        self._full_support_since_s: float | None = None
        self._last: list[bool] | None = None

    def update(self, contact: list[bool], t_s: float) -> list[tuple[str, str, float]]:
        """(kind, leg, duration_s) of the phases that ended at this state."""
        ended: list[tuple[str, str, float]] = []
        if self._last is not None:
            for leg, (was, now) in enumerate(zip(self._last, contact, strict=True)):
                if was and not now:
                    self._lift_off_s[leg] = t_s
                elif not was and now and self._lift_off_s[leg] is not None:
                    duration_s = t_s - self._lift_off_s[leg]
                    if duration_s >= MIN_SWING_S:
                        ended.append(("swing", LEGS[leg], duration_s))
            if all(self._last) and not all(contact) and self._full_support_since_s is not None:
                ended.append(("full_support", "", t_s - self._full_support_since_s))
        if all(contact) and (self._last is None or not all(self._last)):
            self._full_support_since_s = t_s if self._last is not None else None
        self._last = contact
        return ended


class LogStream:
    """Log records of one robot's traffic; feed it every sample in the order received."""

    def __init__(self, robot: str, config: LogStreamConfig | None = None) -> None:
        self.keys = Keys(robot)
        self.config = config or LogStreamConfig()
        self.codec = LogCodec()
        self.scene = RobotScene(robot) if self.config.with_scene else None
        self._sequences = _Counters()
        self._phases = PhaseMeter()
        self._planner_recipe: tuple[str, str] | None = None  # (recipe, deviations)
        self._described = False
        self._states_since_description = 0
        self._fixed_frames_sent = False
        self.metadata: list[tuple[str, dict[str, str]]] = []  # (name, record) not yet written

    def records(self, key: str, payload: bytes, log_time_ns: int,
                publish_time_ns: int | None = None) -> list[LogRecord]:
        """The log records of one received sample (usually one; more for plans and states)."""
        publish_time_ns = publish_time_ns or log_time_ns
        out: list[LogRecord] = []

        def add(topic: str, schema: LogSchema, data: bytes, own_sequence: Any = None,
                encoding: str = "protobuf") -> None:
            out.append(LogRecord(topic, schema, encoding, data, log_time_ns, publish_time_ns,
                                 self._sequences.take(topic, own_sequence)))

        if self.scene is not None and self._describe_now(key):
            add(ROBOT_DESCRIPTION_TOPIC, ROBOT_DESCRIPTION_SCHEMA,
                json.dumps({"data": self.scene.urdf}).encode(), encoding="json")
        if key == self.keys.gait_set:
            try:
                fields = decode_patch(payload, GaitParams)
            except MessageError as exc:
                add(key, self.codec.schema(RAW_SCHEMA), self.codec.encode_raw(payload, str(exc)))
            else:
                add(key, self.codec.schema(GAIT_REQUEST_SCHEMA),
                    self.codec.encode_gait_request(fields))
            return out
        try:
            msg = decode(payload)
        except MessageError as exc:
            add(key, self.codec.schema(RAW_SCHEMA), self.codec.encode_raw(payload, str(exc)))
            return out
        before, sequences = len(out), dict(self._sequences.next_sequence)
        try:
            self._add_decoded(key, msg, add, out, log_time_ns)
        except (ValueError, OverflowError) as exc:
            # A valid message its log form cannot hold (a robot time past the protobuf
            # timestamp's int64 seconds): kept whole as raw, no record of it half-written.
            del out[before:]
            self._sequences.next_sequence = sequences
            add(key, self.codec.schema(RAW_SCHEMA),
                self.codec.encode_raw(payload, f"no log form: {exc}"))
        return out

    def _add_decoded(self, key: str, msg: Any, add: Any, out: list[LogRecord],
                     log_time_ns: int) -> None:
        """The records of a decoded message: ``add`` numbers them, scene records go to ``out``."""
        seq = getattr(msg, "seq", None)
        if isinstance(msg, Plan):
            add(key, self.codec.schema(PLAN_TICK_SCHEMA), self.codec.encode_plan_tick(msg), seq)
            if msg.k % self.config.horizon_every_ticks == 0:
                # Its own consecutive sequence: the decimation is no gap (the plan's seq is inside).
                add(key + HORIZON_SUFFIX, self.codec.schema(Plan.SCHEMA), self.codec.encode(msg))
                if self.scene is not None:
                    out.append(self._foxglove_record(
                        SCENE_TOPIC, self.scene.planned_feet(msg, log_time_ns), log_time_ns))
            return
        add(key, self.codec.schema(msg.SCHEMA), self.codec.encode(msg), seq)
        if isinstance(msg, PlannerLatent) and (msg.recipe, msg.deviations) != self._planner_recipe:
            self._planner_recipe = (msg.recipe, msg.deviations)
            self.metadata.append(("vaeloco.planner", {
                "topic": key, "recipe": msg.recipe, "deviations": msg.deviations,
                "from_k": str(msg.k),
                "drive_dim": str(msg.drive_dim), "trot_dim": str(msg.trot_dim),
                "latent_size": str(len(msg.z))}))
        if isinstance(msg, RobotState) and key == self.keys.state:
            contact = [bool(c > 0.5) for c in msg.contact]
            for kind, leg, duration_s in self._phases.update(contact, msg.t):
                add(GAIT_PHASES_TOPIC, self.codec.schema(GAIT_PHASE_SCHEMA),
                    self.codec.encode_gait_phase(kind, leg, duration_s, msg.t))
            if self.scene is not None:
                out += self._scene_records(msg, log_time_ns)

    def _describe_now(self, key: str) -> bool:
        """The URDF goes out with the first sample, and again every ``describe_every_ticks``
        states if set (a live view's late subscribers)."""
        if not self._described:
            self._described = True
            return True
        every = self.config.describe_every_ticks
        if every is None or key != self.keys.state:
            return False
        self._states_since_description += 1
        if self._states_since_description < every:
            return False
        self._states_since_description = 0
        return True

    def _scene_records(self, state: RobotState, log_time_ns: int) -> list[LogRecord]:
        cfg, out = self.config, []
        if state.k % cfg.tf_every_ticks == 0:
            fixed = state.k % cfg.fixed_tf_every_ticks == 0 or not self._fixed_frames_sent
            self._fixed_frames_sent = True
            tf = self.scene.transforms(state, log_time_ns, include_fixed=fixed)
            out.append(self._foxglove_record(TF_TOPIC, tf, log_time_ns))
        if state.k % cfg.scene_every_ticks == 0:
            scene = self.scene.feet(state, log_time_ns)
            out.append(self._foxglove_record(SCENE_TOPIC, scene, log_time_ns))
        return out

    def _foxglove_record(self, topic: str, message: Any, time_ns: int) -> LogRecord:
        schema = type(message).get_schema()
        return LogRecord(topic, LogSchema(schema.name, schema.encoding, bytes(schema.data)),
                         "protobuf", message.encode(), time_ns, time_ns,
                         self._sequences.take(topic))
