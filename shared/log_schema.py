"""The log form of the message contracts: one protobuf schema per contract, derived from its specs.

MCAP logs and the live Foxglove view carry every vaeloco message as protobuf (Foxglove's native
binary encoding, self-described by a ``FileDescriptorSet`` stored with each schema), so a log is
compact and every channel opens in Foxglove without conversion. The mapping is mechanical:

- ``int`` → ``int64``, ``float`` → ``double``, ``bool``, ``str`` → ``string``;
- arrays → packed ``repeated float``: float32 rounded to ``MANTISSA_BITS`` = 15 mantissa bits,
  a relative resolution of 3e-5 (3e-5 rad at 1 rad, 0.15 mm at 5 m, 2.4 mN·m at 80 N·m: finer
  than the robot's encoders and its torque and force estimates). The zeroed low bits are what
  lets zstd compress the log (float noise does not compress). A (H, n) plan array is stored
  row-major, flat: there are no nested arrays, which Foxglove's message paths cannot index;
- a nested contract (the plan's ``gait``) → its own message type;
- every message with a tick ``k`` gains ``timestamp`` (``google.protobuf.Timestamp``): its robot
  time, the sim's own ``t`` for states and clocks (``RobotState``, ``Clock``) and ``k`` × the
  control tick for the rest. That ``t`` itself is stored as the timestamp.

Four log-only schemas: ``vaeloco.GaitPhase`` (a measured swing or full-support phase, derived
from the recorded contacts), ``vaeloco.PlanTick`` (a plan without its horizon: tick, sender, source,
the planned contacts of that tick and the gait; see ``shared/log_stream`` for why),
``vaeloco.GaitRequest`` (a user's partial ``gait/set``, every field optional) and
``vaeloco.Raw`` (a payload that is not a valid message, kept with the reason).
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory, timestamp_pb2
from google.protobuf.message import Message as ProtoMessage

from vaeloco.shared.clock import TICK_S
from vaeloco.shared.messages import (
    ANY,
    SCHEMAS,
    FieldSpec,
    GaitParams,
    Message,
    Plan,
)

PACKAGE = "vaeloco"
PLAN_TICK_SCHEMA = "vaeloco.PlanTick"
GAIT_REQUEST_SCHEMA = "vaeloco.GaitRequest"
RAW_SCHEMA = "vaeloco.Raw"
GAIT_PHASE_SCHEMA = "vaeloco.GaitPhase"
_TIMESTAMP_TYPE = ".google.protobuf.Timestamp"
MANTISSA_BITS = 15  # of float32's 23: 4.5 significant digits
PLAN_TICK_ARRAYS = ("contact",)  # the plan arrays a PlanTick keeps (their first row)
_F = descriptor_pb2.FieldDescriptorProto
_SCALAR_TYPES = {"int": _F.TYPE_INT64, "float": _F.TYPE_DOUBLE, "bool": _F.TYPE_BOOL,
                 "str": _F.TYPE_STRING}


@dataclass(frozen=True)
class LogSchema:
    """A schema as MCAP and Foxglove want it: name, encoding and the serialized descriptors."""

    name: str
    encoding: str  # "protobuf"
    data: bytes  # a serialized google.protobuf.FileDescriptorSet


def _short(schema_name: str) -> str:
    return schema_name.split(".", 1)[1]


def _add_field(message: descriptor_pb2.DescriptorProto, name: str, number: int, kind: int,
               repeated: bool = False, type_name: str = "", optional: bool = False) -> None:
    field = message.field.add(name=name, number=number, type=kind,
                              label=_F.LABEL_REPEATED if repeated else _F.LABEL_OPTIONAL)
    if type_name:
        field.type_name = type_name
    if optional:  # proto3 `optional`: presence is kept (a synthetic one-field oneof)
        field.proto3_optional = True
        field.oneof_index = len(message.oneof_decl)
        message.oneof_decl.add(name=f"_{name}")


def _contract_message(cls: type[Message], name: str, *, tick_only: bool = False,
                      all_optional: bool = False) -> descriptor_pb2.DescriptorProto:
    message = descriptor_pb2.DescriptorProto(name=name)
    specs = cls.field_specs()
    number = 1
    if "k" in specs:
        _add_field(message, "timestamp", number, _F.TYPE_MESSAGE, type_name=_TIMESTAMP_TYPE)
        number += 1
    for field_name, spec in specs.items():
        if field_name == "t":
            continue  # the robot time (RobotState, Clock): stored as `timestamp`
        if tick_only and spec.kind == "array" and field_name not in PLAN_TICK_ARRAYS:
            continue
        if spec.kind == "array":
            _add_field(message, field_name, number, _F.TYPE_FLOAT, repeated=True)
        elif spec.kind == "message":
            _add_field(message, field_name, number, _F.TYPE_MESSAGE,
                       type_name=f".{spec.message.SCHEMA}")
        else:
            _add_field(message, field_name, number, _SCALAR_TYPES[spec.kind],
                       optional=all_optional)
        number += 1
    if cls is Plan and not tick_only:
        _add_field(message, "horizon_rows", number, _F.TYPE_INT64)
    return message


def _file_descriptor_set(schema_name: str) -> descriptor_pb2.FileDescriptorSet:
    """The descriptors of one log schema and everything it uses."""
    proto = descriptor_pb2.FileDescriptorProto(name=f"{schema_name}.proto", package=PACKAGE,
                                               syntax="proto3")
    timestamp_file = descriptor_pb2.FileDescriptorProto()
    timestamp_pb2.DESCRIPTOR.CopyToProto(timestamp_file)
    if schema_name == RAW_SCHEMA:
        raw = proto.message_type.add(name=_short(RAW_SCHEMA))
        _add_field(raw, "payload", 1, _F.TYPE_BYTES)
        _add_field(raw, "text", 2, _F.TYPE_STRING)
        _add_field(raw, "error", 3, _F.TYPE_STRING)
        return descriptor_pb2.FileDescriptorSet(file=[proto])
    if schema_name == GAIT_PHASE_SCHEMA:
        phase = proto.message_type.add(name=_short(GAIT_PHASE_SCHEMA))
        _add_field(phase, "timestamp", 1, _F.TYPE_MESSAGE, type_name=_TIMESTAMP_TYPE)
        _add_field(phase, "kind", 2, _F.TYPE_STRING)  # "swing" or "full_support"
        _add_field(phase, "leg", 3, _F.TYPE_STRING)  # LF, RF, LH, RH; "" for full support
        _add_field(phase, "duration_s", 4, _F.TYPE_DOUBLE)
        proto.dependency.append(timestamp_file.name)
        return descriptor_pb2.FileDescriptorSet(file=[timestamp_file, proto])
    if schema_name == GAIT_REQUEST_SCHEMA:
        proto.message_type.append(_contract_message(GaitParams, _short(GAIT_REQUEST_SCHEMA),
                                                    all_optional=True))
        return descriptor_pb2.FileDescriptorSet(file=[proto])
    cls = Plan if schema_name == PLAN_TICK_SCHEMA else SCHEMAS[schema_name]
    proto.message_type.append(_contract_message(cls, _short(schema_name),
                                                tick_only=schema_name == PLAN_TICK_SCHEMA))
    for spec in cls.field_specs().values():
        if spec.kind == "message":
            proto.message_type.append(_contract_message(spec.message, _short(spec.message.SCHEMA)))
    if "k" in cls.field_specs():
        proto.dependency.append(timestamp_file.name)
        return descriptor_pb2.FileDescriptorSet(file=[timestamp_file, proto])
    return descriptor_pb2.FileDescriptorSet(file=[proto])


LOG_SCHEMA_NAMES = (*SCHEMAS, PLAN_TICK_SCHEMA, GAIT_REQUEST_SCHEMA, RAW_SCHEMA,
                    GAIT_PHASE_SCHEMA)


def message_class_from_descriptors(schema_name: str, data: bytes) -> type[ProtoMessage]:
    """The protobuf class of ``schema_name`` built from a serialized FileDescriptorSet (what a
    reader does with the schema stored in a log)."""
    descriptors = descriptor_pb2.FileDescriptorSet.FromString(data)
    pool = descriptor_pool.DescriptorPool()
    for file in descriptors.file:
        pool.Add(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))


def round_mantissa(values: np.ndarray, bits: int = MANTISSA_BITS) -> np.ndarray:
    """``values`` as float32 rounded to nearest with ``bits`` mantissa bits (the rest zero).
    A finite value beyond float32's range (±3.4e38, which the codec lets through on unbounded
    fields) becomes ±inf."""
    with np.errstate(over="ignore"):
        as_float32 = np.ascontiguousarray(values, dtype=np.float32)
    drop = 23 - bits
    if drop <= 0:
        return as_float32
    raw = as_float32.view(np.uint32)
    keep = np.uint32((0xFFFFFFFF >> drop) << drop)
    # A carry out of the mantissa rounds into the exponent, as it should (finite values only).
    return ((raw + np.uint32(1 << (drop - 1))) & keep).view(np.float32)


def _set_timestamp(stamp: Any, seconds: float) -> None:
    whole = math.floor(seconds)
    stamp.seconds = whole
    stamp.nanos = min(round((seconds - whole) * 1e9), 999_999_999)


class LogCodec:
    """Encodes contracts into their log form; one instance per writer (it caches the classes)."""

    def __init__(self) -> None:
        self._schemas: dict[str, LogSchema] = {}
        self._classes: dict[str, type[ProtoMessage]] = {}

    def schema(self, name: str) -> LogSchema:
        if name not in self._schemas:
            if name not in LOG_SCHEMA_NAMES:
                raise KeyError(f"no log schema {name!r}")
            data = _file_descriptor_set(name).SerializeToString()
            self._schemas[name] = LogSchema(name, "protobuf", data)
            self._classes[name] = message_class_from_descriptors(name, data)
        return self._schemas[name]

    def _new(self, name: str) -> ProtoMessage:
        self.schema(name)
        return self._classes[name]()

    def encode(self, msg: Message) -> bytes:
        """The log form of a contract (a plan with its whole horizon, flattened row-major)."""
        pb = self._new(msg.SCHEMA)
        self._fill(pb, msg, row=None)
        if isinstance(msg, Plan):
            pb.horizon_rows = int(msg.q.shape[0])
        return pb.SerializeToString()

    def encode_plan_tick(self, plan: Plan) -> bytes:
        """A plan without its horizon (``PlanTick``): the planned contacts of tick ``plan.k``."""
        pb = self._new(PLAN_TICK_SCHEMA)
        self._fill(pb, plan, row=0, arrays=PLAN_TICK_ARRAYS)
        return pb.SerializeToString()

    def encode_gait_request(self, fields: dict[str, Any]) -> bytes:
        """A validated partial gait update (``decode_patch`` of ``GaitParams``)."""
        pb = self._new(GAIT_REQUEST_SCHEMA)
        for name, value in fields.items():
            setattr(pb, name, value)
        return pb.SerializeToString()

    def encode_gait_phase(self, kind: str, leg: str, duration_s: float, end_s: float) -> bytes:
        """A measured phase that ended at robot time ``end_s``."""
        pb = self._new(GAIT_PHASE_SCHEMA)
        _set_timestamp(pb.timestamp, end_s)
        pb.kind, pb.leg, pb.duration_s = kind, leg, duration_s
        return pb.SerializeToString()

    def encode_raw(self, payload: bytes, error: str) -> bytes:
        """A payload that is not a valid message, with why; ``text`` if it is UTF-8."""
        pb = self._new(RAW_SCHEMA)
        pb.payload = payload
        with contextlib.suppress(UnicodeDecodeError):
            pb.text = payload.decode("utf-8")
        pb.error = error
        return pb.SerializeToString()

    def _fill(self, pb: ProtoMessage, msg: Message, row: int | None,
              arrays: tuple[str, ...] | None = None) -> None:
        specs = msg.field_specs()
        if "k" in specs:
            robot_time_s = msg.t if "t" in specs else msg.k * TICK_S
            _set_timestamp(pb.timestamp, robot_time_s)
        array_fields: list[tuple[str, np.ndarray]] = []
        for name, spec in specs.items():
            if name == "t":
                continue
            value = getattr(msg, name)
            if spec.kind == "array":
                if arrays is None or name in arrays:
                    array = value[row] if row is not None and _is_horizon(spec) else value
                    array_fields.append((name, np.ravel(array)))
            elif spec.kind == "message":
                self._fill(getattr(pb, name), value, row=None)
            else:
                setattr(pb, name, value)
        if not array_fields:
            return
        rounded = round_mantissa(np.concatenate([a for _, a in array_fields])).tolist()
        start = 0
        for name, array in array_fields:  # one rounding pass for all the message's arrays
            getattr(pb, name).extend(rounded[start:start + array.size])
            start += array.size


def _is_horizon(spec: FieldSpec) -> bool:
    return len(spec.shape) == 2 and spec.shape[0] == ANY
