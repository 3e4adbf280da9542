"""`vaeloco paper bce --quick`: two models that differ only in detach_bce, trained on the same
fresh data, and the map of each one's stance boundary over its gait dims.

At this budget (1500 steps, width 32, 30 s of data) the attached model's stance boundary was the
crisper one for 7 of 8 seeds (10 → 90 % width 0.24-0.43 against 0.37-0.97 cloud stds; seed 5
the other way, 0.71 against 0.57, and still at 3000 steps), at 300 steps for about half of them
(REPRODUCTION.md). The quick run is seed 0 (0.24 against 0.44) and repeats exactly, so the
paper's ordering (§V-B) is asserted: a detach that did not take effect would make the two models
one and fail it. The angles are not asserted: the paper's ≈ 30° rotation of the detached
boundary is a full-budget finding (`vaeloco paper bce --data ...`)."""

import json
import math

from vaeloco.paper.bce_detach import QUICK_STEPS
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
    assert runs["attached"]["steps"] == runs["detached"]["steps"] == QUICK_STEPS
    assert runs["attached"]["width_std"] < runs["detached"]["width_std"]
    assert result["cost"]["cpu_s"] > 0.0 and result["cost"]["wall_s"] > 0.0
