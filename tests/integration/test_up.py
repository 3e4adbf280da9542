"""`vaeloco up` over real processes on loopback, read back from the MCAP it writes."""

import re
import subprocess
import sys

from vaeloco import log
from vaeloco.launcher import free_port

DURATION_S = 10


def test_up_records_every_channel_without_loss(tmp_path):
    """Sim, recorder and operator only: the robot stands in freeze mode (real time)."""
    out = subprocess.run(
        [sys.executable, "-m", "vaeloco.cli", "--log-level", "WARNING", "up", "--robot",
         "anymal_b", "--duration", str(DURATION_S), "--record", str(tmp_path), "--port",
         str(free_port()), "--planner", "none"], capture_output=True, text=True, timeout=180)
    assert out.returncode == 0, out.stderr[-3000:]
    match = re.search(r"^MCAP: (.+)$", out.stdout, re.MULTILINE)
    assert match, out.stdout
    run = log.load(match.group(1))
    topics = set(run.channels)
    states = run["sim/state"]
    for service in ("sim", "operator", "recorder"):
        assert f"vaeloco/anymal_b/{service}/stats" in topics
    assert "vaeloco/anymal_b/operator/gait" in topics
    expected = 400 * DURATION_S
    assert abs(len(states) - expected) <= 0.01 * expected, len(states)
    seqs = states["seq"].tolist()
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs))), "sequence gaps or reordering"
    # Standing in freeze mode with only sim, recorder and operator.
    heights = states["base_pos_world"][400:, 2]
    assert heights.max() - heights.min() < 0.01 and heights.min() > 0.4
