"""`vaeloco paper bce --quick`: two models that differ only in detach_bce, trained on the same
fresh data, and the map of each one's stance boundary over its gait dims.

Which boundary is crisper is not asserted here: at this budget (300 steps, width 32, 30 s of
data) it goes either way with the seed (BENCHMARKS.md); the paper's comparison is at the full
budget (`vaeloco paper bce --data ...`)."""

import json
import math

from vaeloco.paper.cli import paper


def test_quick_bce_detach(tmp_path):
    paper(["bce", "--quick", "--out", str(tmp_path)], standalone_mode=False)
    assert (tmp_path / "bce_detach.png").stat().st_size > 20_000
    result = json.loads((tmp_path / "bce_detach.json").read_text())
    runs = result["runs"]
    assert not runs["attached"]["detach_bce"] and runs["detached"]["detach_bce"]
    for run in runs.values():
        assert math.isfinite(run["width_std"]) and 0.0 <= run["angle_deg"] <= 45.0
        assert run["boundary_points"] > 0 and 0.05 < run["stance_fraction"] < 0.95
    assert runs["attached"]["steps"] == runs["detached"]["steps"] == 300
