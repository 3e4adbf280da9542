"""The codec accepts every valid message and rejects every malformed one with a reason."""

import json

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.helpers import CORRUPTIONS, corrupt, valid_message
from vaeloco.shared.messages import (
    MESSAGE_TYPES,
    GaitParams,
    JointCommand,
    Message,
    MessageError,
    Plan,
    RobotState,
    decode,
    decode_patch,
    encode,
    from_map,
    json_schema,
    to_json_obj,
    to_map,
)


def assert_same(a: Message, b: Message) -> None:
    assert type(a) is type(b)
    for name in a.field_specs():
        va, vb = getattr(a, name), getattr(b, name)
        if isinstance(va, np.ndarray):
            np.testing.assert_array_equal(va, vb)
        elif isinstance(va, Message):
            assert_same(va, vb)
        else:
            assert va == vb, name


@pytest.mark.parametrize("cls", MESSAGE_TYPES, ids=lambda c: c.SCHEMA)
def test_every_message_round_trips_bit_exact(cls):
    msg = valid_message(cls, np.random.default_rng(0))
    assert_same(decode(encode(msg), cls), msg)
    assert_same(decode(encode(msg)), msg)  # by schema name


@pytest.mark.parametrize("cls", MESSAGE_TYPES, ids=lambda c: c.SCHEMA)
def test_json_form_matches_its_schema_shape(cls):
    msg = valid_message(cls, np.random.default_rng(1))
    obj = json.loads(json.dumps(to_json_obj(msg)))
    schema = json_schema(cls)
    assert set(obj) == set(schema["properties"])
    for name, prop in schema["properties"].items():
        python_type = {"integer": int, "number": (int, float), "boolean": bool, "string": str,
                       "array": list, "object": dict}[prop["type"]]
        assert isinstance(obj[name], python_type), name


def applicable_corruptions() -> list[tuple[type[Message], str]]:
    rng = np.random.default_rng(2)
    return [(cls, how) for cls in MESSAGE_TYPES for how in CORRUPTIONS
            if corrupt(cls, to_map(valid_message(cls, rng)), how, rng)]


@pytest.mark.parametrize(("cls", "how"), applicable_corruptions(),
                         ids=lambda p: p if isinstance(p, str) else p.SCHEMA)
def test_contract_violations_are_rejected_with_a_reason(cls, how):
    rng = np.random.default_rng(2)
    bad = corrupt(cls, to_map(valid_message(cls, rng)), how, rng)
    with pytest.raises(MessageError) as excinfo:
        decode(msgpack.packb(bad, use_bin_type=True), cls)
    assert str(excinfo.value)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=400))
def test_arbitrary_bytes_never_decode_to_a_message_by_accident(payload):
    try:
        msg = decode(payload)
    except MessageError:
        return
    # Only a payload that really is a valid message may decode; then it must re-encode the same.
    assert_same(decode(encode(msg)), msg)


@settings(max_examples=200, deadline=None)
@given(st.dictionaries(st.text(max_size=12), st.one_of(
    st.none(), st.booleans(), st.integers(-(2**63), 2**63 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8), st.lists(st.floats(), max_size=13)), max_size=8))
def test_random_maps_are_rejected_unless_valid(obj):
    with pytest.raises(MessageError):
        decode(msgpack.packb(obj, use_bin_type=True), RobotState)


def test_out_of_range_values_are_rejected():
    rng = np.random.default_rng(3)
    cmd = to_map(valid_message(JointCommand, rng))
    cmd["kp"] = {"dtype": "<f8", "shape": [12], "data": np.full(12, 5000.0).tobytes()}
    with pytest.raises(MessageError, match="out of range"):
        decode(msgpack.packb(cmd), JointCommand)


def test_plan_accepts_any_horizon_but_consistent_columns():
    rng = np.random.default_rng(4)
    for horizon in (1, 20, 40):
        plan = valid_message(Plan, rng, horizon)
        assert decode(encode(plan), Plan).q.shape == (horizon, 12)
    bad = to_map(valid_message(Plan, rng, 20))
    bad["q"] = {"dtype": "<f8", "shape": [20, 11], "data": b"\0" * 8 * 220}
    with pytest.raises(MessageError, match="shape"):
        decode(msgpack.packb(bad), Plan)


class TestGaitPatch:
    def test_json_from_the_command_line_is_accepted(self):
        assert decode_patch(b'{"swing_s": 0.2, "vx": 0.3}', GaitParams) == {"swing_s": 0.2,
                                                                              "vx": 0.3}

    def test_msgpack_is_accepted(self):
        assert decode_patch(msgpack.packb({"stance_s": 0.05}), GaitParams) == {"stance_s": 0.05}

    @pytest.mark.parametrize("payload", [
        b'{"swing_s": 0.2', b'{"swing_s": NaN}', b'{"swing_s": Infinity}', b'{"swing": 0.2}',
        b'{"swing_s": 5.0}', b'{"swing_s": "fast"}', b'{"swing_s": true}', b'{}', b"[1, 2]",
        b'{"schema": "vaeloco.Plan", "swing_s": 0.2}', b"\xff\xfe", b"",
    ])
    def test_bad_requests_are_rejected(self, payload):
        with pytest.raises(MessageError):
            decode_patch(payload, GaitParams)


def test_from_map_fills_nothing_silently():
    with pytest.raises(MessageError, match="missing"):
        from_map({"schema": GaitParams.SCHEMA, "v": 1, "swing_s": 0.3}, GaitParams)


HOSTILE_PAYLOADS = {
    "schema is a list": msgpack.packb({"schema": [], "v": 1}),
    "schema is a map": msgpack.packb({"schema": {"a": 1}}),
    "integer of 5000 digits": b'{"swing_s": ' + b"9" * 5000 + b"}",
    "nested 100000 deep": b"[" * 100_000 + b"]" * 100_000,
    "integer beyond float": b'{"swing_s": 1' + b"0" * 400 + b"}",
}


@pytest.mark.parametrize("payload", HOSTILE_PAYLOADS.values(), ids=HOSTILE_PAYLOADS.keys())
def test_hostile_payloads_are_rejected_as_bad_input_not_internal_errors(payload):
    with pytest.raises(MessageError):
        decode(payload)
    with pytest.raises(MessageError):
        decode_patch(payload, GaitParams)
