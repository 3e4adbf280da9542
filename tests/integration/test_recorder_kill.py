"""A recorder killed with SIGKILL: its log form finishes the log by itself, and
`vaeloco log recover` makes the same log from the spool."""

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
    assert ks == list(range(ks[0], ks[-1] + 1)), "states missing inside the recovered span"
    # the sim's first states may go out before its session has learnt the recorder's
    # subscription (a fresh process on a loaded machine): at most its first 0.1 s
    assert ks[0] < 40, f"the log starts at tick {ks[0]}"
    assert k_at_kill - ks[-1] <= 400, f"lost {k_at_kill - ks[-1]} states (> 1 s)"
    # the orphaned converter process reaches the end of the dead recorder's spool and closes
    # the log: a finished file (MCAP magic at its end) with the same states
    killed = tmp_path / "killed.mcap"
    deadline = time.monotonic() + 60.0
    while not _ends_with_magic(killed) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert _ends_with_magic(killed), "the log form never finished the killed recorder's log"
    assert log.load(killed)["sim/state"]["k"].tolist() == ks


def _ends_with_magic(path) -> bool:
    with open(path, "rb") as f:
        f.seek(0, 2)
        if f.tell() < 8:
            return False
        f.seek(-8, 2)
        return f.read() == b"\x89MCAP0\r\n"
