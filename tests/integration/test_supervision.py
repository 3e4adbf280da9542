"""`vaeloco up` keeps its services up: a WBC killed with SIGKILL is restarted, the drives hold the
robot meanwhile, and the launcher says so on its error key and in its output; a WBC stopped
(SIGSTOP) for 1 s is not restarted and takes over again when it continues.

In lockstep (so that a loaded machine cannot make it flaky): while no controller is alive the
sim runs on in real time, so the drives' hold is what keeps the robot up until the restarted WBC
is back; a stopped WBC is still alive, so the sim waits for it. The hold is made longer than the
default 20 s (``DRIVE_HOLD_S``): on a loaded 2-core machine a restarted WBC took more than 20 s
to start (it starts while the sim runs on in real time), and how fast it starts is not what
this test is about; that it commands again is (the sim's last mode).
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time

import numpy as np

from vaeloco import log
from vaeloco.launcher import free_port

DURATION_S = 24.0
DRIVE_HOLD_S = 60.0


def test_a_killed_wbc_is_restarted_and_the_robot_stands_throughout(tmp_path):
    proc = subprocess.Popen(
        [sys.executable, "-m", "vaeloco.cli", "--log-level", "WARNING", "up", "--robot",
         "anymal_b", "--lockstep", "--planner", "stand", "--duration", str(DURATION_S), "--record",
         str(tmp_path), "--port", str(free_port()), "--drive-hold-s", str(DRIVE_HOLD_S)],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    lines: list[str] = []
    wbc_up, wbc_restarted = threading.Event(), threading.Event()

    def read() -> None:
        for line in proc.stdout:
            lines.append(line)
            if re.search(r"wbc up \(pid \d+\)", line):
                wbc_up.set()
            if re.search(r"wbc restarted \(pid \d+\)", line):
                wbc_restarted.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        assert wbc_up.wait(180), "".join(lines)
        while not any(line.startswith("running") for line in lines):
            time.sleep(0.1)
        time.sleep(4.0)  # standing under the WBC
        (pid,) = [int(m.group(1)) for line in lines
                  if (m := re.search(r"wbc up \(pid (\d+)\)", line))]
        os.kill(pid, signal.SIGKILL)
        assert wbc_restarted.wait(60), "".join(lines)
        time.sleep(5.0)  # the new WBC up and commanding
        (pid,) = [int(m.group(1)) for line in lines
                  if (m := re.search(r"wbc restarted \(pid (\d+)\)", line))]
        os.kill(pid, signal.SIGSTOP)
        time.sleep(1.0)
        os.kill(pid, signal.SIGCONT)
        assert proc.wait(timeout=DURATION_S + 120) == 0, "".join(lines)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        reader.join(timeout=5)
    output = "".join(lines)
    assert re.search(r"wbc exited with code -9: restarting in 1 s", output), output
    assert re.search(r"wbc restarted \(pid \d+\)", output), output
    (mcap,) = tmp_path.glob("*.mcap")
    run = log.load(mcap)
    heights = run["sim/state"]["base_pos_world"][:, 2]
    assert heights.min() > 0.4, heights.min()  # held up, then stood again
    modes = run["sim/stats"]["mode"].tolist()
    holds = [i for i, (a, b) in enumerate(zip(modes, modes[1:], strict=False))
             if a == "command" and b == "hold"]
    assert len(holds) == 1, modes  # held while the WBC was dead
    assert modes[-1] == "command"  # and commanded again since
    assert len(re.findall(r"wbc exited with code", output)) == 1  # a stopped one is not restarted
    reasons = run["launcher/error"]["reason"].tolist()
    assert any("restarted" in r for r in reasons), reasons
    stand_error = np.abs(heights[-400:] - heights[:400].mean()).max()
    assert stand_error < 0.02  # standing where it stood before the kill
