"""`vaeloco paper mid-swing --quick`: the cadence changed while a foot is in the air — what must
hold whatever the budget: a foot was in the air at the request, the robot keeps walking, and the
swings after the change are measurably shorter than before it (from the sim's contacts)."""

import json
import math

from vaeloco.paper.cli import paper


def test_quick_mid_swing(tmp_path):
    paper(["mid-swing", "--quick", "--out", str(tmp_path)], standalone_mode=False)
    assert (tmp_path / "mid_swing.png").stat().st_size > 10_000
    result = json.loads((tmp_path / "mid_swing.json").read_text())
    assert result["fell"] is None
    changed = result["changed_swing"]
    assert changed is not None, "no foot was in the air at the request"
    assert changed["take_off_s"] < result["requested_at_s"] < changed["touch_down_s"]
    assert all(math.isfinite(changed[k]) for k in ("duration_s", "ideal_duration_s", "error"))
    before = [s["duration_s"] for s in result["swings"]
              if s["touch_down_s"] < changed["take_off_s"]]
    assert before, "no complete swing before the change was measured"
    old_s, new_s = result["config"]["from_swing_s"], result["config"]["to_swing_s"]
    assert abs(sorted(before)[len(before) // 2] / old_s - 1.0) < 0.15
    assert result["swings_after"]["count"] >= 4
    assert result["swings_after"]["median_s"] < 0.5 * (old_s + new_s)
