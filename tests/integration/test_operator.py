"""The operator over Zenoh: `zenoh put` (zenoh-cli), `vaeloco gait set/get`, late joiners."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

from tests.helpers import client_session, loopback_system, wait_alive
from vaeloco.shared.keys import Keys
from vaeloco.shared.messages import GaitParams, decode

ZENOH_CLI = str(Path(sys.executable).with_name("zenoh"))


def gait_now(session, keys) -> GaitParams:
    reply = next(r for r in session.get(keys.gait, timeout=2.0) if r.ok is not None)
    return decode(reply.ok.payload.to_bytes(), GaitParams)


def test_gait_is_set_by_zenoh_put_and_the_cli_and_read_back():
    keys = Keys("anymal_b")
    with loopback_system() as procs:
        session = client_session(procs.endpoint)
        procs.start("run", "operator")
        wait_alive(session, keys.alive("operator"))
        # zenoh-cli's put exits right after session.put: in its default peer mode it may not
        # have learnt the operator's subscription yet and the sample goes nowhere (measured,
        # intermittently, even seconds after start). Client mode routes through the router and is
        # reliable, so that is what the README tells users to run.
        out = subprocess.run([ZENOH_CLI, "--mode", "client", "--connect", procs.endpoint, "put",
                              "-k", keys.gait_set,
                              "-v", '{"swing_s": 0.3, "vx": 0.2, "amplitude": 1.5}'],
                             capture_output=True, text=True, timeout=30)
        assert out.returncode == 0, out.stderr
        time.sleep(1.0)  # the effective gait ramps (0.5 m/s² for vx)
        gait = gait_now(session, keys)
        assert gait.swing_s == 0.3 and gait.vx == 0.2
        cli = [sys.executable, "-m", "vaeloco.cli", "gait"]
        env = os.environ.copy()
        out = subprocess.run(cli + ["set", "--stance", "0.05", "--connect", procs.endpoint],
                             capture_output=True, text=True, timeout=30, env=env)
        assert out.returncode == 0, out.stderr
        time.sleep(0.3)
        out = subprocess.run(cli + ["get", "--connect", procs.endpoint], capture_output=True,
                             text=True, timeout=30, env=env)
        assert out.returncode == 0, out.stderr
        read = json.loads(out.stdout)
        assert read["stance_s"] == 0.05 and read["swing_s"] == 0.3 and read["vx"] == 0.2
        # A bad request through zenoh-cli changes nothing.
        subprocess.run([ZENOH_CLI, "--mode", "client", "--connect", procs.endpoint, "put",
                        "-k", keys.gait_set,
                        "-v", '{"swing_s": NaN}'], capture_output=True, timeout=30)
        time.sleep(0.3)
        assert gait_now(session, keys).swing_s == 0.3
        session.close()


def test_requests_outside_the_measured_envelope_and_oversized_pushes_are_refused_with_a_reason():
    """The probe's "every range extreme at once" and a push larger than the robot survives:
    both valid messages, both refused by the service that owns them, nothing changes."""
    import numpy as np

    from vaeloco.shared.messages import Error, Push, RobotState, encode

    keys = Keys("anymal_b")
    with loopback_system() as procs:
        session = client_session(procs.endpoint)
        errors: dict[str, list[str]] = {"operator": [], "sim": []}
        lateral_mps: list[float] = []

        def on_error(sample):
            err = decode(sample.payload.to_bytes(), Error)
            errors[err.service].append(err.reason)

        def on_state(sample):
            lateral_mps.append(float(decode(sample.payload.to_bytes(),
                                            RobotState).base_twist_base[1]))

        subs = [session.declare_subscriber(keys.error(s), on_error) for s in errors]
        subs.append(session.declare_subscriber(keys.state, on_state))
        procs.start("run", "operator", "--planner-mode", "vae")
        procs.start("run", "sim")
        wait_alive(session, keys.alive("operator"))
        wait_alive(session, keys.alive("sim"))
        time.sleep(0.5)
        before = gait_now(session, keys)
        session.put(keys.gait_set, b'{"swing_s": 0.1, "stance_s": 0, "vx": 1, "vy": 0.5, '
                                   b'"wz": 1, "amplitude": 10}')
        session.put(keys.push, encode(Push(force_world=np.array([0.0, 500.0, 0.0]),
                                           duration_s=2.0)))
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and not all(errors.values()):
            time.sleep(0.05)
        assert any("gait envelope" in r for r in errors["operator"]), errors
        assert any("fall_test" in r for r in errors["sim"]), errors
        pushed_from = len(lateral_mps)
        time.sleep(0.5)  # 500 N for 0.5 s would have thrown it sideways at > 5 m/s
        assert max(abs(v) for v in lateral_mps[pushed_from:]) < 0.05
        assert gait_now(session, keys).swing_s == before.swing_s
        assert gait_now(session, keys).amplitude == before.amplitude
        for sub in subs:
            sub.undeclare()
        session.close()
