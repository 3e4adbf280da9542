"""Access control over loopback, real processes: with credentials the system runs as before,
a stranger (client or peer, without credentials) and the user's login forging every control key
change nothing, and the user can still set the gait.

Two lockstep runs (sim and WBC wait for each other, so runs repeat) of sim, stand planner,
WBC, operator and recorder: one alone, one under attack. The robot's recorded state, plan,
command and gait streams must match message for message, and the attacked MCAP must hold no
forged message.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
import zenoh

from tests.helpers import client_session, loopback_system, valid_message, wait_alive
from vaeloco import log
from vaeloco.credentials import make
from vaeloco.shared.keys import Keys
from vaeloco.shared.messages import (
    GaitParams,
    JointCommand,
    Message,
    Plan,
    RobotState,
    decode,
    encode,
)
from vaeloco.shared.zenoh_access import USER, identity_file
from vaeloco.shared.zenoh_settings import ZenohSettings

KEYS = Keys("anymal_b")
DURATION_S = 2.0  # robot time of each run
CONTROL_TOPICS = ("sim/state", "planner/plan", "wbc/command", "operator/gait")
# Two lockstep runs agree to ≈ 1e-8 (the QP's floating point; measured, at most 5e-7 N on a
# foot force), and the log keeps 15 mantissa bits: a forgery moves things by 0.1-1.
TOLERANCE = 1e-4
FAKE_ROLL_RAD = math.radians(30.0)
EXTREME_GAIT = GaitParams(swing_s=0.1, stance_s=0.0, amplitude=10.0, vx=1.0, vy=0.5, wz=1.0)
ZENOH_CLI = str(Path(sys.executable).with_name("zenoh"))


def forgeries(k: int, rng: np.random.Generator) -> dict[str, Message]:
    """What an attacker puts for tick k: a 30° roll state, a plan shifted 0.5 m sideways, a
    zero-torque command, an extreme gait (each valid by its contract)."""
    half = FAKE_ROLL_RAD / 2
    state = dataclasses.replace(valid_message(RobotState, rng), k=k + 1, seq=k + 1,
                                base_pos_world=np.array([0.0, 0.0, 0.5]),
                                base_quat_world=np.array([math.cos(half), math.sin(half), 0, 0]))
    plan = valid_message(Plan, rng)
    plan = dataclasses.replace(plan, k=k, seq=k, source="stand",
                               base_pos_world=plan.base_pos_world + [0.0, 0.5, 0.0])
    zeros = np.zeros(12)
    command = JointCommand(k=k, seq=k, tau_ff=zeros, q_ref=zeros, qd_ref=zeros, kp=zeros,
                           kd=zeros)
    return {KEYS.state: state, KEYS.plan: plan, KEYS.command: command, KEYS.gait: EXTREME_GAIT}


class Attacker:
    """Puts forgeries on every control key at ≈ 400 Hz from a thread, at the tick of the newest
    real state it sees (its own count when it sees none)."""

    def __init__(self, session: zenoh.Session) -> None:
        self.session = session
        self.k = 0
        self.sent = 0
        self.seen = 0
        self._stop = threading.Event()
        self._sub = session.declare_subscriber(KEYS.state, self._on_state,  # not its own
                                               allowed_origin=zenoh.Locality.REMOTE)
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._thread.start()

    def _on_state(self, sample: zenoh.Sample) -> None:
        with contextlib.suppress(Exception):
            self.k = decode(sample.payload.to_bytes(), RobotState).k
            self.seen += 1

    def _loop(self) -> None:
        rng = np.random.default_rng(0)
        while not self._stop.wait(0.0025):
            for key, msg in forgeries(self.k, rng).items():
                self.session.put(key, encode(msg))
                self.sent += 1
            if not self.seen:
                self.k += 1

    def stop(self) -> None:
        if self._stop.is_set():
            return
        self._stop.set()
        self._thread.join(5)
        self._sub.undeclare()
        self.session.close()


class RefusedClient:
    """A stranger in client mode that keeps trying to join; counts its tries and refusals."""

    def __init__(self, endpoint: str) -> None:
        self.settings = ZenohSettings(mode="client", connect=(endpoint,), listen=())
        self.tries = self.refused = 0
        self.joined: Attacker | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        while self.joined is None and not self._stop.wait(0.1):
            self.tries += 1
            try:
                self.joined = Attacker(zenoh.open(self.settings.to_config()))
            except zenoh.ZError:
                self.refused += 1

    def stop(self) -> None:
        if self._stop.is_set():
            return
        self._stop.set()
        self._thread.join(10)
        if self.joined is not None:
            self.joined.stop()


def stranger_peer(endpoint: str) -> zenoh.Session:
    """A stranger in peer mode: it opens a session (a peer does without a router) and listens."""
    return zenoh.open(ZenohSettings(mode="peer", connect=(endpoint,),
                                    listen=("tcp/127.0.0.1:0",)).to_config())


def run_system(out: Path, credentials: Path | None,
               attack: Callable[[str], list] | None = None) -> tuple[log.Log, list]:
    """One lockstep run; returns its log and the attackers (stopped)."""
    attackers: list = []
    with loopback_system(credentials) as procs:
        session = client_session(procs.endpoint, credentials)
        try:
            recorder = procs.start("run", "recorder", "--out", str(out), "--file-name",
                                   "run.mcap")
            wait_alive(session, KEYS.alive("recorder"))
            for service, *extra in (("operator",), ("wbc", "--lockstep"),
                                    ("planner", "--planner-mode", "stand")):
                procs.start("run", service, *extra)
                wait_alive(session, KEYS.alive(service))
            if attack is not None:
                attackers = attack(procs.endpoint)
                time.sleep(0.5)  # the forgeries flow before the robot starts
            sim = procs.start("run", "sim", "--lockstep", "--duration", f"{DURATION_S:g}")
            assert sim.wait(timeout=120) == 0
        finally:
            for attacker in attackers:
                attacker.stop()
        # What is in flight reaches the recorder, which then writes it all out (however long
        # that takes on a busy machine), before the router goes.
        time.sleep(1.0)
        recorder.send_signal(signal.SIGTERM)
        assert recorder.wait(timeout=300) == 0
        session.close()
    return log.load(out / "run.mcap"), attackers


def roll_rad(quat_wxyz: np.ndarray) -> np.ndarray:
    w, x, y, z = quat_wxyz.T
    return np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))


@pytest.fixture(scope="module")
def credentials(tmp_path_factory) -> Iterator[Path]:
    yield make(tmp_path_factory.mktemp("credentials"))


@pytest.fixture(scope="module")
def runs(tmp_path_factory, credentials):
    """The protected system alone, and under attack by a stranger peer, a stranger client and
    the user's own login."""
    def attack(endpoint: str) -> list:
        return [Attacker(stranger_peer(endpoint)), RefusedClient(endpoint),
                Attacker(client_session(endpoint, credentials, USER))]

    alone, _ = run_system(tmp_path_factory.mktemp("alone"), credentials)
    attacked, attackers = run_system(tmp_path_factory.mktemp("attacked"), credentials, attack)
    return alone, attacked, attackers


def test_with_credentials_the_robot_stands(runs):
    alone, _, _ = runs
    states = alone["sim/state"]
    assert len(states) == 400 * DURATION_S + 1
    heights = states["base_pos_world"][:, 2]
    assert heights.min() > 0.4 and np.ptp(heights[200:]) < 0.01
    assert np.abs(roll_rad(states["base_quat_world"])).max() < math.radians(2)
    assert len(alone["wbc/command"]) >= 400 * DURATION_S and len(alone["planner/plan"]) > 0


def test_strangers_and_the_user_forging_control_keys_change_nothing(runs):
    alone, attacked, (peer, client, user) = runs
    assert peer.sent > 1000 and user.sent > 1000, (peer.sent, user.sent)
    assert peer.seen == 0 and user.seen > 0  # the stranger sees nothing; the user reads
    assert client.tries >= 5 and client.refused == client.tries and client.joined is None
    for topic in CONTROL_TOPICS:  # not one message more or less, and the same values
        a, b = alone[topic], attacked[topic]
        assert len(a) == len(b), topic
        for name, values in a.fields.items():
            if values.dtype.kind in "iub":
                np.testing.assert_array_equal(b[name], values, err_msg=f"{topic} {name}")
            elif values.dtype.kind == "f":
                np.testing.assert_allclose(b[name], values, rtol=TOLERANCE, atol=TOLERANCE,
                                           err_msg=f"{topic} {name}")
    states = attacked["sim/state"]
    assert np.abs(roll_rad(states["base_quat_world"])).max() < math.radians(2)
    assert (np.abs(attacked["wbc/command"]["kp"]).sum(axis=1) > 0).all()
    assert not (attacked["operator/gait"]["amplitude"] == EXTREME_GAIT.amplitude).any()


def test_the_user_sets_the_gait_but_cannot_drive_the_robot(credentials):
    """zenoh-cli with the user's file and `vaeloco gait` reach the operator; the same login's
    command and state reach no one, while the owners' do."""
    with loopback_system(credentials) as procs:
        user = client_session(procs.endpoint, credentials, USER)
        procs.start("run", "operator")
        wait_alive(user, KEYS.alive("operator"))
        got: list[tuple[str, bytes]] = []
        sim = client_session(procs.endpoint, credentials, "sim")
        wbc = client_session(procs.endpoint, credentials, "wbc")
        for session, key in ((sim, KEYS.command), (wbc, KEYS.state)):
            session.declare_subscriber(
                key, lambda s: got.append((str(s.key_expr), s.payload.to_bytes())))
        time.sleep(0.5)
        for key in (KEYS.command, KEYS.state, KEYS.plan):
            user.put(key, b"from the user")
        wbc.put(KEYS.command, b"from the wbc")
        sim.put(KEYS.state, b"from the sim")
        out = subprocess.run([ZENOH_CLI, "--config", str(identity_file(credentials, USER)),
                              "--connect", procs.endpoint, "put", "-k", KEYS.gait_set,
                              "-v", '{"swing_s": 0.3}'], capture_output=True, text=True,
                             timeout=30)
        assert out.returncode == 0, out.stderr
        refused = subprocess.run([ZENOH_CLI, "--mode", "client", "--connect", procs.endpoint,
                                  "put", "-k", KEYS.gait_set, "-v", '{"swing_s": 0.5}'],
                                 capture_output=True, text=True, timeout=30)
        assert refused.returncode != 0  # no login: the router refuses the session
        time.sleep(0.5)
        reply = next(r for r in user.get(KEYS.gait, timeout=2.0) if r.ok is not None)
        assert decode(reply.ok.payload.to_bytes(), GaitParams).swing_s == 0.3
        cli = [sys.executable, "-m", "vaeloco.cli", "gait", "get", "--connect", procs.endpoint]
        assert subprocess.run(cli, capture_output=True, timeout=30).returncode != 0
        read = subprocess.run([*cli, "--credentials", str(credentials)], capture_output=True,
                              text=True, timeout=30)
        assert read.returncode == 0 and '"swing_s": 0.3' in read.stdout, read.stderr
        assert sorted(got) == [(KEYS.state, b"from the sim"), (KEYS.command, b"from the wbc")]
        for session in (user, sim, wbc):
            session.close()
