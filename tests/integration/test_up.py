"""`vaeloco up` over real processes on loopback, read back from the MCAP it writes."""

import json
import re
import subprocess
import sys

from mcap.reader import make_reader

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
    with open(match.group(1), "rb") as f:
        reader = make_reader(f)
        topics = {c.topic for c in reader.get_summary().channels.values()}
        states = [json.loads(m.data) for _, _, m in reader.iter_messages(
            topics=["vaeloco/anymal_b/sim/state"])]
    for service in ("sim", "operator", "recorder"):
        assert f"vaeloco/anymal_b/{service}/stats" in topics
    assert "vaeloco/anymal_b/operator/gait" in topics
    expected = 400 * DURATION_S
    assert abs(len(states) - expected) <= 0.01 * expected, len(states)
    seqs = [s["seq"] for s in states]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs))), "sequence gaps or reordering"
    # Standing in freeze mode, as the issue says it must with only sim, recorder, operator.
    heights = [s["base_pos_world"][2] for s in states[400:]]
    assert max(heights) - min(heights) < 0.01 and min(heights) > 0.4
