"""The log stream takes any payload on any key: a record for each, never an exception."""

import msgpack
import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.helpers import valid_message
from vaeloco.shared.keys import Keys
from vaeloco.shared.log_schema import RAW_SCHEMA, LogCodec, message_class_from_descriptors
from vaeloco.shared.log_stream import LogStream, LogStreamConfig
from vaeloco.shared.messages import MESSAGE_TYPES, RobotState, encode, to_map

KEYS = Keys("anymal_b")
ROBOT_KEYS = [KEYS.state, KEYS.plan, KEYS.command, KEYS.gait_set, KEYS.gait, KEYS.latent,
              KEYS.elbo, KEYS.push, KEYS.reset, KEYS.stats("sim"), KEYS.of("x", "y")]
STREAM = LogStream("anymal_b", LogStreamConfig())


def _mutated(cls, seed: int, field_index: int, value) -> bytes:
    obj = to_map(valid_message(cls, np.random.default_rng(seed)))
    names = sorted(set(obj) - {"schema", "v"})
    obj[names[field_index % len(names)]] = value
    return msgpack.packb(obj, use_bin_type=True)


junk = st.one_of(st.none(), st.booleans(), st.integers(-2**63, 2**64 - 1),
                 st.floats(allow_nan=True), st.text(max_size=20), st.binary(max_size=64),
                 st.lists(st.floats(allow_nan=True), max_size=30),
                 st.dictionaries(st.text(max_size=5), st.integers(-2**63, 2**63 - 1), max_size=3))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(key=st.sampled_from(ROBOT_KEYS), payload=st.binary(max_size=300))
def test_any_bytes_on_any_key_become_records(key, payload):
    records = STREAM.records(key, payload, 10**9)
    assert records and records[-1].topic in (key, "/robot_description")


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(key=st.sampled_from(ROBOT_KEYS), cls=st.sampled_from(MESSAGE_TYPES),
       seed=st.integers(0, 10**6), field_index=st.integers(0, 20), value=junk)
def test_mutated_valid_messages_are_logged_as_themselves_or_raw(key, cls, seed, field_index,
                                                                value):
    payload = _mutated(cls, seed, field_index, value)
    records = [r for r in STREAM.records(key, payload, 10**9) if r.topic == key]
    assert records
    for record in records:
        if record.schema.name == RAW_SCHEMA:
            raw = message_class_from_descriptors(RAW_SCHEMA, record.schema.data)
            assert raw.FromString(record.data).payload == payload
        else:  # it decoded: its log form parses with its own descriptors
            decoded = message_class_from_descriptors(record.schema.name, record.schema.data)
            decoded.FromString(record.data)


def test_a_valid_state_round_trips_through_its_log_form():
    state = valid_message(RobotState, np.random.default_rng(3))
    (record,) = [r for r in LogStream("anymal_b", LogStreamConfig(with_scene=False)).records(
        KEYS.state, encode(state), 10**9)]
    codec = LogCodec()
    cls = message_class_from_descriptors(record.schema.name, codec.schema(RobotState.SCHEMA).data)
    pb = cls.FromString(record.data)
    np.testing.assert_allclose(pb.q, state.q, rtol=4e-5)
    assert pb.k == state.k and abs(pb.timestamp.seconds + pb.timestamp.nanos * 1e-9
                                   - state.t) < 1e-9


def test_a_valid_state_past_the_log_forms_timestamp_range_is_kept_raw():
    """Robot time 9.3e18 s is a valid state (t >= 0) but no protobuf timestamp (int64 seconds):
    the state is logged whole as raw, and the states around it in their own form."""
    stream = LogStream("anymal_b", LogStreamConfig(with_scene=False))
    first, far, after = (valid_message(RobotState, np.random.default_rng(seed))
                         for seed in (4, 5, 6))
    payload_far = msgpack.packb({**to_map(far), "t": 9.3e18}, use_bin_type=True)
    logged = [[r for r in stream.records(KEYS.state, payload, 10**9) if r.topic == KEYS.state]
              for payload in (encode(first), payload_far, encode(after))]
    assert [[r.schema.name for r in records] for records in logged] == [
        [RobotState.SCHEMA], [RAW_SCHEMA], [RobotState.SCHEMA]]
    raw_cls = message_class_from_descriptors(RAW_SCHEMA, logged[1][0].schema.data)
    assert raw_cls.FromString(logged[1][0].data).payload == payload_far
    assert logged[2][0].sequence == after.seq
