"""`vaeloco paper online-ranges --quick`: what must hold whatever the budget — the full support
follows the commanded stance and the step length the commanded velocity. (The paper's step height
following the drive amplitude does not hold for the shipped model: REPRODUCTION.md.)"""

import json
import math

from vaeloco.paper.cli import paper


def test_quick_online_ranges(tmp_path):
    paper(["online-ranges", "--quick", "--out", str(tmp_path)], standalone_mode=False)
    assert (tmp_path / "online_ranges.png").stat().st_size > 10_000
    sweeps = json.loads((tmp_path / "online_ranges.json").read_text())["sweeps"]
    rows = {name: {r["command"]: r for r in rows} for name, rows in sweeps.items()}
    for sweep in rows.values():
        for row in sweep.values():
            assert row["fell"] is None
            assert all(math.isfinite(row[k]) for k in ("full_support_s", "apex_m", "swing_s"))
    stance = rows["stance_s"]
    assert stance[0.3]["full_support_s"] > stance[0.0]["full_support_s"] + 0.15
    assert abs(stance[0.3]["full_support_s"] - 0.3) < 0.06
    walking_in_place = stance[0.0]["step_length_m"]  # vx 0
    assert rows["vx_mps"][0.3]["step_length_m"] > walking_in_place + 0.1
    for row in rows["amplitude_scale"].values():
        assert 0.01 < row["apex_m"] < 0.2  # the feet clear the ground, measured
