"""Every subscriber survives any payload: property-based fuzzing over Zenoh.

Router, sim and WBC (in lockstep, so a loaded machine slows the robot rather than drowning the
recorder), stand planner, operator, monitor and recorder run as processes; a client
publishes hypothesis-generated payloads on every key one of them subscribes to: random bytes,
broken JSON and msgpack, and valid messages with one field replaced by junk. Afterwards every
service is still alive and its process running, the sim still publishes, bad input was counted
as rejections and explained on the error keys, never reported as an internal error, and the
recorder's log reads back with every fuzzed payload it kept.
"""

from __future__ import annotations

import time

import msgpack
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.helpers import (
    blocking_publisher,
    client_session,
    loopback_system,
    valid_message,
    wait_alive,
)
from vaeloco import log
from vaeloco.shared.keys import Keys
from vaeloco.shared.messages import (
    Error,
    GaitOverride,
    GaitParams,
    JointCommand,
    Plan,
    Push,
    Reset,
    RobotState,
    Stats,
    decode,
    to_map,
)

KEYS = Keys("anymal_b")
SERVICES = ("sim", "wbc", "planner", "operator", "monitor", "recorder")
# Every key a service subscribes to, with the contract it expects there.
SUBSCRIBED = {KEYS.command: JointCommand, KEYS.push: Push, KEYS.reset: Reset,
              KEYS.state: RobotState, KEYS.plan: Plan, KEYS.gait: GaitParams,
              KEYS.gait_set: GaitParams, KEYS.override: GaitOverride}
SENT: list[tuple[str, bytes]] = []

junk = st.one_of(st.none(), st.booleans(), st.integers(-2**63, 2**63 - 1),
                 st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
                 st.binary(max_size=32), st.lists(st.floats(allow_nan=True), max_size=25),
                 st.dictionaries(st.text(max_size=4), st.integers(0, 9), max_size=3))


def mutated(cls, seed: int, field_index: int, value) -> bytes:
    obj = to_map(valid_message(cls, np.random.default_rng(seed)))
    names = sorted(set(obj) - {"schema", "v"})
    obj[names[field_index % len(names)]] = value
    return msgpack.packb(obj, use_bin_type=True)


@pytest.fixture(scope="module")
def system(tmp_path_factory):
    out_dir = tmp_path_factory.mktemp("fuzz")
    with loopback_system() as procs:
        session = client_session(procs.endpoint)
        errors: list[Error] = []
        stats: dict[str, Stats] = {}
        states: list[int] = []
        subs = [session.declare_subscriber("vaeloco/anymal_b/*/error", lambda s: errors.append(
                    decode(s.payload.to_bytes(), Error))),
                session.declare_subscriber("vaeloco/anymal_b/*/stats", lambda s: stats.__setitem__(
                    str(s.key_expr).split("/")[2], decode(s.payload.to_bytes(), Stats))),
                session.declare_subscriber(KEYS.state, lambda s: states.append(
                    len(s.payload.to_bytes())))]
        started = {"recorder": procs.start("run", "recorder", "--out", str(out_dir),
                                           "--file-name", "fuzz.mcap")}
        wait_alive(session, KEYS.alive("recorder"))
        for service, args in (("operator", []), ("wbc", ["--lockstep"]),
                              ("planner", ["--planner-mode", "stand"]), ("monitor", []),
                              ("sim", ["--lockstep"])):
            started[service] = procs.start("run", service, *args)
            wait_alive(session, KEYS.alive(service))
        publishers = {key: blocking_publisher(session, key) for key in SUBSCRIBED}
        yield {"session": session, "procs": started, "errors": errors, "stats": stats,
               "states": states, "publishers": publishers, "mcap": out_dir / "fuzz.mcap",
               "all": procs}
        for sub in subs:
            sub.undeclare()
        session.close()


def put(system, key: str, payload: bytes) -> None:
    SENT.append((key, payload))
    system["publishers"][key].put(payload)
    time.sleep(0.002)  # a flood is a different test: here every payload must be looked at


@settings(max_examples=100, deadline=None, suppress_health_check=[
    HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(key=st.sampled_from(sorted(SUBSCRIBED)), payload=st.one_of(
    st.binary(max_size=200), st.text(max_size=80).map(str.encode),
    st.builds(lambda d: msgpack.packb(d), st.dictionaries(st.text(max_size=6), junk,
                                                          max_size=4))))
def test_random_payloads_on_every_subscribed_key(system, key, payload):
    put(system, key, payload)


@settings(max_examples=100, deadline=None, suppress_health_check=[
    HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(key=st.sampled_from(sorted(SUBSCRIBED)), seed=st.integers(0, 10**6),
       field_index=st.integers(0, 20), value=junk)
def test_mutated_valid_messages_on_every_subscribed_key(system, key, seed, field_index, value):
    cls = SUBSCRIBED[key]
    put(system, key, mutated(cls, seed, field_index, value))


def test_every_service_survived_and_said_why(system):
    time.sleep(2.5)  # the last stats beat after the last payload
    session = system["session"]
    for service, proc in system["procs"].items():
        assert proc.poll() is None, f"{service} exited with {proc.returncode}"
        wait_alive(session, KEYS.alive(service), timeout_s=5)
    n_states = len(system["states"])
    time.sleep(0.5)
    assert len(system["states"]) > n_states, "the sim stopped publishing"
    internal = [e for e in system["errors"] if "internal error" in e.reason]
    assert not internal, internal[0].reason[:2000]
    rejected = sum(s.msgs_rejected for s in system["stats"].values())
    assert rejected > 100, {n: s.msgs_rejected for n, s in system["stats"].items()}
    assert len(SENT) >= 200


def test_the_recorder_kept_what_was_sent(system):
    for name, proc in system["procs"].items():  # the traffic stops first; then the recorder
        if name != "recorder":                   # writes out its backlog and finishes the file
            proc.terminate()
            proc.wait(timeout=30)
    system["procs"]["recorder"].terminate()
    assert system["procs"]["recorder"].wait(timeout=240) == 0
    run = log.load(system["mcap"])
    raw = sum(len(c) for c in run.channels.values() if c.schema == "vaeloco.Raw")
    assert raw > 100  # the bad payloads, kept with the reason they are bad
