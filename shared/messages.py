"""Message contracts (DESIGN §3) and their msgpack codec.

Every payload on the wire is a msgpack map ``{"schema": NAME, "v": VERSION, <fields>}``. Arrays
travel as ``{"dtype": "<f8", "shape": [...], "data": <bytes>}`` (plain lists of numbers are also
accepted, so hand-written JSON works). Decoding validates the schema name and version, the set of
field names, each array's dtype and shape, that every number is finite and, where a field declares
one, that it lies in range. Anything else raises :class:`MessageError` with a reason a person can
act on.

Units are SI; legs are ordered LF, RF, LH, RH, joints HAA, HFE, KFE per leg (the canonical order of
``vaeloco.shared.robots``).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, TypeVar

import msgpack
import numpy as np

from vaeloco.shared.clock import TICK_S

ARRAY_DTYPE = "<f8"
ANY = -1  # a shape entry that accepts any length (the plan horizon)


class MessageError(ValueError):
    """A payload that does not satisfy its contract; the message says why."""


@dataclass(frozen=True)
class FieldSpec:
    """Contract of one field: its kind, array shape and the closed range of allowed values."""

    kind: str  # "int" | "float" | "bool" | "str" | "array" | "message"
    shape: tuple[int, ...] = ()
    low: float = -math.inf
    high: float = math.inf
    choices: tuple[str, ...] = ()
    message: type[Message] | None = None


def _spec(kind: str, shape: tuple[int, ...] = (), low: float = -math.inf, high: float = math.inf,
          choices: tuple[str, ...] = (), message: type[Message] | None = None) -> dict[str, Any]:
    return {"spec": FieldSpec(kind, shape, low, high, choices, message)}


def _array(*shape: int, low: float = -math.inf, high: float = math.inf) -> Any:
    return field(metadata=_spec("array", tuple(shape), low, high))


def _float(low: float = -math.inf, high: float = math.inf, default: float | None = None) -> Any:
    if default is None:
        return field(metadata=_spec("float", low=low, high=high))
    return field(default=default, metadata=_spec("float", low=low, high=high))


def _int(low: float = 0, high: float = 2**63 - 1, default: int | None = None) -> Any:
    if default is None:
        return field(metadata=_spec("int", low=low, high=high))
    return field(default=default, metadata=_spec("int", low=low, high=high))


def _str(*choices: str, default: str | None = None) -> Any:
    if default is None:
        return field(metadata=_spec("str", choices=choices))
    return field(default=default, metadata=_spec("str", choices=choices))


def _bool(default: bool | None = None) -> Any:
    if default is None:
        return field(metadata=_spec("bool"))
    return field(default=default, metadata=_spec("bool"))


class Message:
    """Base of every contract; subclasses are frozen dataclasses with a schema name and version."""

    SCHEMA: ClassVar[str]
    VERSION: ClassVar[int] = 1

    @classmethod
    def field_specs(cls) -> dict[str, FieldSpec]:
        return _FIELD_SPECS[cls]


# --------------------------------------------------------------------------------------------
# The contracts
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class RobotState(Message):
    """What the robot measures each control tick (400 Hz), published by the sim."""

    SCHEMA: ClassVar[str] = "vaeloco.RobotState"
    k: int = _int()
    t: float = _float(0.0)  # sim time, s
    seq: int = _int()
    base_pos_world: np.ndarray = _array(3)  # m
    base_quat_world: np.ndarray = _array(4, low=-1.0, high=1.0)  # w x y z
    base_twist_base: np.ndarray = _array(6)  # linear m/s then angular rad/s, base frame
    q: np.ndarray = _array(12)  # rad
    qd: np.ndarray = _array(12)  # rad/s
    tau: np.ndarray = _array(12)  # applied joint torque, N·m
    foot_pos_base: np.ndarray = _array(12)  # m, base frame, 3 per leg
    foot_force_world: np.ndarray = _array(12)  # ground reaction on each foot, N, world frame
    contact: np.ndarray = _array(4, low=0.0, high=1.0)  # 1 = foot in contact


@dataclass(frozen=True, eq=False)
class JointCommand(Message):
    """Joint-drive set-points for tick k: tau = tau_ff + kp (q_ref - q) + kd (qd_ref - qd)."""

    SCHEMA: ClassVar[str] = "vaeloco.JointCommand"
    k: int = _int()
    seq: int = _int()
    tau_ff: np.ndarray = _array(12)  # N·m
    q_ref: np.ndarray = _array(12)  # rad
    qd_ref: np.ndarray = _array(12)  # rad/s
    kp: np.ndarray = _array(12, low=0.0, high=1000.0)  # N·m/rad
    kd: np.ndarray = _array(12, low=0.0, high=100.0)  # N·m·s/rad


@dataclass(frozen=True, eq=False)
class GaitParams(Message):
    """Gait parameters in effect (operator/gait). Ranges are the operator's validation bounds."""

    SCHEMA: ClassVar[str] = "vaeloco.GaitParams"
    swing_s: float = _float(0.1, 0.6, default=0.5)  # one diagonal pair's swing (paper §IV-A)
    stance_s: float = _float(0.0, 0.4, default=0.075)  # full support between swings (§IV-A)
    amplitude: float = _float(0.0, 10.0, default=0.0)  # drive-signal amplitude; 0 = stand
    vx: float = _float(-1.0, 1.0, default=0.0)  # m/s, base frame
    vy: float = _float(-0.5, 0.5, default=0.0)  # m/s, base frame
    wz: float = _float(-1.0, 1.0, default=0.0)  # rad/s


@dataclass(frozen=True, eq=False)
class Plan(Message):
    """References over the horizon at 400 Hz (row i is tick k + i); the WBC ignores who planned."""

    SCHEMA: ClassVar[str] = "vaeloco.Plan"
    k: int = _int()
    seq: int = _int()
    source: str = _str("vae", "expert", "stand")
    # What the swing feet track: "feet" = foot_pos_world/foot_vel_world as given; "joints" = the
    # forward kinematics of q/qd (what the VAE sends, paper §III-B).
    swing_reference: str = _str("feet", "joints")
    base_pos_world: np.ndarray = _array(ANY, 3)  # m
    base_quat_world: np.ndarray = _array(ANY, 4, low=-1.0, high=1.0)  # w x y z
    base_twist_base: np.ndarray = _array(ANY, 6)  # m/s, rad/s, base frame
    q: np.ndarray = _array(ANY, 12)  # rad
    qd: np.ndarray = _array(ANY, 12)  # rad/s
    foot_pos_world: np.ndarray = _array(ANY, 12)  # m
    foot_vel_world: np.ndarray = _array(ANY, 12)  # m/s
    contact: np.ndarray = _array(ANY, 4, low=0.0, high=1.0)  # planned stance (1) or swing (0)
    gait: GaitParams = field(default_factory=GaitParams, metadata=_spec("message",
                                                                        message=GaitParams))


@dataclass(frozen=True, eq=False)
class GaitOverride(Message):
    """A temporary patch of gait parameters (monitor → operator) that expires by itself."""

    SCHEMA: ClassVar[str] = "vaeloco.GaitOverride"
    seq: int = _int()
    swing_s: float = _float(0.1, 0.6)
    expiry_s: float = _float(0.0, 60.0)  # how long the patch lasts, s


@dataclass(frozen=True, eq=False)
class Elbo(Message):
    SCHEMA: ClassVar[str] = "vaeloco.Elbo"
    k: int = _int()
    seq: int = _int()
    elbo: float = _float()
    kl: float = _float()
    recon: float = _float()
    threshold: float = _float()
    disturbed: bool = _bool()


@dataclass(frozen=True, eq=False)
class DisturbanceEvent(Message):
    SCHEMA: ClassVar[str] = "vaeloco.DisturbanceEvent"
    k: int = _int()
    seq: int = _int()
    kind: str = _str("start", "end")
    elbo: float = _float()


# Which latent dims the VAE planner writes: "paper" = z[d] only (§III-B); "quadrature" = z[d] and
# the dims in quadrature with it (ours). The one list every option and contract takes.
LATENT_RECIPES = ("paper", "quadrature")
DEFAULT_RECIPE = "quadrature"  # every service's and command's default


@dataclass(frozen=True, eq=False)
class PlannerLatent(Message):
    """The VAE planner's latent of one tick (planner/latent): what its plan was decoded from."""

    SCHEMA: ClassVar[str] = "vaeloco.PlannerLatent"
    # 2: recipe and z_encoded; 3: action; 4: drive_swing_s; 5: deviations
    VERSION: ClassVar[int] = 5
    k: int = _int()
    seq: int = _int()
    drive: float = _float()  # drive signal value A sin^3(phi) written into z[drive_dim]
    z: np.ndarray = _array(ANY)  # the low-passed latent the plan was decoded from
    drive_dim: int = _int()
    trot_dim: int = _int(low=-1)  # -1: the model has no trot dim
    # "paper": only z[drive_dim] is written (§III-B); "quadrature": the phase dims too (ours).
    recipe: str = _str(*LATENT_RECIPES)
    z_encoded: np.ndarray = _array(ANY)  # the encoder's posterior mean of the window, unwritten
    # the decoder's action (vx, vy, wz; m/s, rad/s): the commanded twist, plus the twist
    # feedback's correction when that option is on
    action: np.ndarray = _array(3)
    # the swing the drive ran at [s]: the commanded one, or the cadence map's for it (ours)
    drive_swing_s: float = _float(0.0)
    # our deviations from the paper's planner, as results name them ("cadence map + twist
    # feedback 1/s"; empty: none)
    deviations: str = _str(default="")


# The contract's bounds: what a push may say. What the sim accepts without a fall test is far
# less (services/sim/push_limits.py: the pushes the robot was measured to survive).
MAX_PUSH_FORCE_N = 500.0
MAX_PUSH_DURATION_S = 2.0


@dataclass(frozen=True, eq=False)
class Push(Message):
    """A constant force on the base's centre of mass (world frame) for a duration."""

    SCHEMA: ClassVar[str] = "vaeloco.Push"
    VERSION: ClassVar[int] = 2  # 2: fall_test
    force_world: np.ndarray = _array(3, low=-MAX_PUSH_FORCE_N, high=MAX_PUSH_FORCE_N)  # N
    duration_s: float = _float(TICK_S, MAX_PUSH_DURATION_S)  # at least one control tick
    # True: apply it even beyond the survivable limits (the robot may fall); False: the sim
    # refuses a push larger than the robot was measured to survive.
    fall_test: bool = _bool(default=False)


@dataclass(frozen=True, eq=False)
class Reset(Message):
    """Put the robot back in its nominal stance at (x, y) with a yaw; drives back to freeze."""

    SCHEMA: ClassVar[str] = "vaeloco.Reset"
    x_m: float = _float(-100.0, 100.0, default=0.0)
    y_m: float = _float(-100.0, 100.0, default=0.0)
    yaw_rad: float = _float(-math.pi, math.pi, default=0.0)


@dataclass(frozen=True, eq=False)
class Stats(Message):
    """1 Hz heartbeat of a service: loop timing and message counters."""

    SCHEMA: ClassVar[str] = "vaeloco.Stats"
    service: str = _str()
    seq: int = _int()
    uptime_s: float = _float(0.0)
    loop_p50_ms: float = _float(0.0)
    loop_p99_ms: float = _float(0.0)
    loop_max_ms: float = _float(0.0)
    deadline_misses: int = _int()
    msgs_in: int = _int()
    msgs_out: int = _int()
    msgs_rejected: int = _int()
    mode: str = _str(default="")


@dataclass(frozen=True, eq=False)
class Error(Message):
    """What a service rejected or what went wrong, and why."""

    SCHEMA: ClassVar[str] = "vaeloco.Error"
    service: str = _str()
    seq: int = _int()
    key: str = _str()
    reason: str = _str()


@dataclass(frozen=True, eq=False)
class TickDone(Message):
    """Lockstep (``<service>/tick``): the sender has handled the states up to k and sent
    everything it decided from them, so the sim may step (``shared/lockstep.py``)."""

    SCHEMA: ClassVar[str] = "vaeloco.TickDone"
    k: int = _int(low=-1)  # -1: following the sim's lockstep, no state handled yet


@dataclass(frozen=True, eq=False)
class Clock(Message):
    """The robot clock (``sim/clock``): the tick and time of every ``CLOCK_TICKS``-th state, for
    the services that need robot time but not the robot (the operator, the scenario)."""

    SCHEMA: ClassVar[str] = "vaeloco.Clock"
    k: int = _int()
    t: float = _float(0.0)  # sim time of state k, s


MESSAGE_TYPES: tuple[type[Message], ...] = (
    RobotState, JointCommand, GaitParams, Plan, GaitOverride, Elbo, DisturbanceEvent, Push, Reset,
    Stats, Error, PlannerLatent, TickDone, Clock,
)
SCHEMAS: dict[str, type[Message]] = {cls.SCHEMA: cls for cls in MESSAGE_TYPES}
_FIELD_SPECS: dict[type, dict[str, FieldSpec]] = {
    cls: {f.name: f.metadata["spec"] for f in dataclasses.fields(cls)} for cls in MESSAGE_TYPES
}

M = TypeVar("M", bound=Message)


# --------------------------------------------------------------------------------------------
# Encoding
# --------------------------------------------------------------------------------------------

def _encode_value(spec: FieldSpec, value: Any) -> Any:
    if spec.kind == "array":
        array = np.ascontiguousarray(value, dtype=np.float64)
        return {"dtype": ARRAY_DTYPE, "shape": list(array.shape), "data": array.tobytes()}
    if spec.kind == "message":
        return to_map(value)
    return value


def to_map(msg: Message) -> dict[str, Any]:
    """The msgpack map of a message (arrays as raw little-endian float64)."""
    out: dict[str, Any] = {"schema": msg.SCHEMA, "v": msg.VERSION}
    for name, spec in msg.field_specs().items():
        out[name] = _encode_value(spec, getattr(msg, name))
    return out


def encode(msg: Message) -> bytes:
    """Serialise a message to its wire form."""
    return msgpack.packb(to_map(msg), use_bin_type=True)


# --------------------------------------------------------------------------------------------
# Decoding and validation
# --------------------------------------------------------------------------------------------

def _check_range(name: str, spec: FieldSpec, value: float | np.ndarray) -> None:
    if spec.low == -math.inf and spec.high == math.inf:
        return
    if isinstance(value, np.ndarray):
        bad = value.min() < spec.low or value.max() > spec.high
    else:
        bad = not spec.low <= value <= spec.high
    if bad:
        raise MessageError(f"field '{name}' out of range [{spec.low}, {spec.high}]: {value}")


def _decode_array(name: str, spec: FieldSpec, raw: Any) -> np.ndarray:
    if isinstance(raw, dict):
        if set(raw) != {"dtype", "shape", "data"}:
            raise MessageError(f"field '{name}': array map needs exactly dtype, shape and data")
        if raw["dtype"] != ARRAY_DTYPE:
            raise MessageError(f"field '{name}': dtype {raw['dtype']!r}, expected {ARRAY_DTYPE!r}")
        shape = raw["shape"]
        if (not isinstance(shape, list) or not shape
                or not all(isinstance(n, int) and n >= 0 for n in shape)):
            raise MessageError(f"field '{name}': malformed shape {shape!r}")
        data = raw["data"]
        if not isinstance(data, bytes) or len(data) != 8 * math.prod(shape):
            raise MessageError(f"field '{name}': data does not hold {shape} float64 values")
        array = np.frombuffer(data, dtype=np.float64).reshape(shape)
    elif isinstance(raw, list):
        try:
            array = np.array(raw, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise MessageError(f"field '{name}': not a numeric array ({exc})") from None
        if any(isinstance(v, bool) for v in np.ravel(np.array(raw, dtype=object))):
            raise MessageError(f"field '{name}': booleans are not numbers")
    else:
        raise MessageError(f"field '{name}': expected an array, got {type(raw).__name__}")
    expected = spec.shape
    if array.ndim != len(expected) or any(
        want != ANY and got != want for got, want in zip(array.shape, expected, strict=True)
    ):
        shown = tuple("H" if n == ANY else n for n in expected)
        raise MessageError(f"field '{name}': shape {array.shape}, expected {shown}")
    if array.size == 0:
        raise MessageError(f"field '{name}': empty array")
    # One cheap reduction first: NaN and ±inf poison the sum (so does overflow, checked exactly).
    if not math.isfinite(array.sum()) and not np.isfinite(array).all():
        raise MessageError(f"field '{name}': contains NaN or inf")
    _check_range(name, spec, array)
    return array


def _decode_value(name: str, spec: FieldSpec, raw: Any) -> Any:
    if spec.kind == "array":
        return _decode_array(name, spec, raw)
    if spec.kind == "message":
        if not isinstance(raw, dict):
            raise MessageError(f"field '{name}': expected a {spec.message.SCHEMA} map")
        return from_map(raw, spec.message)
    if spec.kind == "bool":
        if not isinstance(raw, bool):
            raise MessageError(f"field '{name}': expected a boolean, got {raw!r}")
        return raw
    if spec.kind == "str":
        if not isinstance(raw, str):
            raise MessageError(f"field '{name}': expected a string, got {raw!r}")
        if spec.choices and raw not in spec.choices:
            raise MessageError(f"field '{name}': {raw!r} is not one of {list(spec.choices)}")
        return raw
    if isinstance(raw, bool) or not isinstance(raw, int | float):
        raise MessageError(f"field '{name}': expected a number, got {raw!r}")
    if spec.kind == "int":
        if not isinstance(raw, int):
            raise MessageError(f"field '{name}': expected an integer, got {raw!r}")
        _check_range(name, spec, raw)
        return raw
    try:
        value = float(raw)
    except OverflowError:
        raise MessageError(f"field '{name}': an integer of {len(str(abs(raw)))} digits is out of "
                           "range") from None
    if not math.isfinite(value):
        raise MessageError(f"field '{name}': {value} is not finite")
    _check_range(name, spec, value)
    return value


def _check_header(obj: Any, cls: type[Message] | None) -> type[Message]:
    if not isinstance(obj, dict):
        raise MessageError(f"payload is not a map but {type(obj).__name__}")
    schema = obj.get("schema")
    if not isinstance(schema, str):
        raise MessageError(f"schema must be a string, got {type(schema).__name__}")
    if cls is None:
        if schema not in SCHEMAS:
            raise MessageError(f"unknown schema {schema!r}")
        cls = SCHEMAS[schema]
    elif schema != cls.SCHEMA:
        raise MessageError(f"schema {schema!r}, expected {cls.SCHEMA!r}")
    if obj.get("v") != cls.VERSION:
        raise MessageError(f"{cls.SCHEMA} version {obj.get('v')!r}, expected {cls.VERSION}")
    return cls


@dataclass(frozen=True)
class _WireArray:
    """An array field as the fast path checks it."""

    name: str
    spec: FieldSpec
    dims: list[int] | None  # the wire shape it must have; None: a dim is ANY (the horizon)
    nbytes: int  # the data's length for fixed dims
    bounded: bool  # has a finite low or high


def _wire_array(name: str, spec: FieldSpec) -> _WireArray:
    fixed = ANY not in spec.shape
    return _WireArray(name, spec, list(spec.shape) if fixed else None,
                      8 * math.prod(spec.shape) if fixed else -1,
                      spec.low != -math.inf or spec.high != math.inf)


_WIRE_ARRAYS: dict[type, tuple[_WireArray, ...]] = {
    cls: tuple(_wire_array(name, spec) for name, spec in specs.items() if spec.kind == "array")
    for cls, specs in _FIELD_SPECS.items()
}


def _decode_wire_arrays(cls: type[Message], obj: dict[str, Any]) -> dict[str, np.ndarray] | None:
    """Every array field of a well-formed wire map in one pass (the common case: float64 maps
    of the right shape, finite and in range): their bytes joined, one NaN/inf reduction over all
    of them, each array a view of that buffer. None at the first thing that is not so; the
    per-field path then finds and names it."""
    fields = _WIRE_ARRAYS[cls]
    if not fields:
        return {}
    chunks, shapes = [], []
    for wire in fields:
        raw = obj[wire.name]
        if type(raw) is not dict or len(raw) != 3 or raw.get("dtype") != ARRAY_DTYPE:
            return None
        shape, data = raw.get("shape"), raw.get("data")
        if type(data) is not bytes:
            return None
        if wire.dims is not None:  # equal values: reshaped to the spec's own ints below
            if shape != wire.dims or len(data) != wire.nbytes:
                return None
            shape = wire.spec.shape
        else:
            if type(shape) is not list or len(shape) != len(wire.spec.shape):
                return None
            for got, want in zip(shape, wire.spec.shape, strict=True):
                if type(got) is not int or got <= 0 or (want != ANY and got != want):
                    return None
            if len(data) != 8 * math.prod(shape):
                return None
        chunks.append(data)
        shapes.append(shape)
    values = np.frombuffer(b"".join(chunks), dtype=np.float64)
    if not math.isfinite(values.sum()) and not np.isfinite(values).all():
        return None
    arrays, offset = {}, 0
    for wire, shape, data in zip(fields, shapes, chunks, strict=True):
        end = offset + len(data) // 8
        array = values[offset:end]
        offset = end
        if len(shape) > 1:
            array = array.reshape(shape)
        if wire.bounded and (array.min() < wire.spec.low or array.max() > wire.spec.high):
            return None
        arrays[wire.name] = array
    return arrays


def from_map(obj: Any, cls: type[M] | None = None) -> M:
    """Validate a decoded map against its contract and build the message."""
    cls = _check_header(obj, cls)
    specs = cls.field_specs()
    names = set(obj) - {"schema", "v"}
    unknown = names - set(specs)
    if unknown:
        raise MessageError(f"{cls.SCHEMA}: unknown fields {sorted(unknown)}")
    missing = set(specs) - names
    if missing:
        raise MessageError(f"{cls.SCHEMA}: missing fields {sorted(missing)}")
    arrays = _decode_wire_arrays(cls, obj)
    if arrays is None:  # something is wrong or unusual (lists, NaN, range): field by field
        values = {name: _decode_value(name, specs[name], obj[name]) for name in specs}
    else:
        values = {name: arrays[name] if name in arrays else
                  _decode_value(name, specs[name], obj[name]) for name in specs}
    return cls(**values)


def _unpack(payload: bytes) -> Any:
    try:
        return msgpack.unpackb(payload, raw=False, strict_map_key=True)
    except Exception as exc:  # msgpack raises a family of unrelated exception types
        raise MessageError(f"malformed msgpack: {exc}") from None


def decode(payload: bytes, cls: type[M] | None = None) -> M:
    """Parse and validate a wire payload; ``cls=None`` accepts any known schema."""
    return from_map(_unpack(payload), cls)


def decode_patch(payload: bytes, cls: type[M]) -> dict[str, Any]:
    """Parse a partial update of ``cls`` given as JSON or msgpack, validating every field present.

    Schema and version may be omitted (a hand-typed ``zenoh put``); when given they must match.
    Returns the validated fields; raises :class:`MessageError` on any problem.
    """
    obj = _parse_json_or_msgpack(payload)
    if not isinstance(obj, dict):
        raise MessageError(f"{cls.SCHEMA} update must be a map, got {type(obj).__name__}")
    if "schema" in obj or "v" in obj:
        _check_header(obj, cls)
    specs = cls.field_specs()
    names = set(obj) - {"schema", "v"}
    unknown = names - set(specs)
    if unknown:
        raise MessageError(f"{cls.SCHEMA}: unknown fields {sorted(unknown)}")
    if not names:
        raise MessageError(f"{cls.SCHEMA} update names no field")
    return {name: _decode_value(name, specs[name], obj[name]) for name in sorted(names)}


def _parse_json_or_msgpack(payload: bytes) -> Any:
    stripped = payload.lstrip()
    if stripped[:1] in (b"{", b"["):
        try:
            return json.loads(payload.decode("utf-8"), parse_constant=_reject_constant)
        except MessageError:
            raise
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise MessageError(f"malformed JSON: {exc}") from None
        except RecursionError:
            raise MessageError("malformed JSON: nested too deeply") from None
        except ValueError as exc:  # e.g. an integer of more digits than Python converts
            raise MessageError(f"malformed JSON: {exc}") from None
    return _unpack(payload)


def _reject_constant(name: str) -> float:
    raise MessageError(f"JSON constant {name} is not a finite number")


# --------------------------------------------------------------------------------------------
# JSON for logs (Foxglove reads JSON with a jsonschema)
# --------------------------------------------------------------------------------------------

def to_json_obj(msg: Message) -> dict[str, Any]:
    """A JSON-ready dict of the message (arrays as nested lists)."""
    out: dict[str, Any] = {}
    for name, spec in msg.field_specs().items():
        value = getattr(msg, name)
        if spec.kind == "array":
            out[name] = value.tolist()
        elif spec.kind == "message":
            out[name] = to_json_obj(value)
        else:
            out[name] = value
    return out


def json_schema(cls: type[Message]) -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) describing ``to_json_obj`` of ``cls``."""
    properties: dict[str, Any] = {}
    for name, spec in cls.field_specs().items():
        if spec.kind == "array":
            item: dict[str, Any] = {"type": "number"}
            for n in reversed(spec.shape):
                item = {"type": "array", "items": item}
                if n != ANY:
                    item["minItems"] = item["maxItems"] = n
            properties[name] = item
        elif spec.kind == "message":
            properties[name] = json_schema(spec.message)
        else:
            kind = {"int": "integer", "float": "number", "bool": "boolean", "str": "string"}
            properties[name] = {"type": kind[spec.kind]}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": cls.SCHEMA,
        "type": "object",
        "properties": properties,
        "required": list(properties),
    }
