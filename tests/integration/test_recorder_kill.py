"""A recorder killed with SIGKILL leaves a file that `vaeloco log recover` repairs."""

import signal
import subprocess
import sys
import threading
import time

from tests.helpers import client_session, loopback_system, wait_alive
from vaeloco import log
from vaeloco.shared.keys import Keys
from vaeloco.shared.messages import RobotState, decode


def test_killed_recorder_loses_at_most_the_last_second(tmp_path):
    keys = Keys("anymal_b")
    with loopback_system() as procs:
        session = client_session(procs.endpoint)
        latest = {"k": -1}
        lock = threading.Lock()

        def on_state(sample):
            state = decode(sample.payload.to_bytes(), RobotState)
            with lock:
                latest["k"] = state.k

        recorder = procs.start("run", "recorder", "--out", str(tmp_path), "--file-name",
                               "killed.mcap")
        wait_alive(session, keys.alive("recorder"))
        sub = session.declare_subscriber(keys.state, on_state)
        procs.start("run", "sim", "--duration", "8")
        wait_alive(session, keys.alive("sim"))
        time.sleep(4.0)
        recorder.send_signal(signal.SIGKILL)
        with lock:
            k_at_kill = latest["k"]
        recorder.wait()
        sub.undeclare()
        session.close()
    assert k_at_kill > 1000
    fixed = tmp_path / "fixed.mcap"
    out = subprocess.run([sys.executable, "-m", "vaeloco.cli", "log", "recover",
                          str(tmp_path / "killed.mcap"), str(fixed)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    ks = log.load(fixed)["sim/state"]["k"].tolist()
    assert ks[0] == 0 and ks == list(range(ks[0], ks[-1] + 1))
    assert k_at_kill - ks[-1] <= 400, f"lost {k_at_kill - ks[-1]} states (> 1 s)"
