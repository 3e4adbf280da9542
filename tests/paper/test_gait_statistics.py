"""`vaeloco paper gait-statistics --quick`: finite numbers, the figure, the expert's planned ZMP
on its support line (it plans with a ZMP constraint) and the VAE's swings following the command."""

import json
import math

from vaeloco.paper.cli import paper


def test_quick_gait_statistics(tmp_path):
    paper(["gait-statistics", "--quick", "--out", str(tmp_path)], standalone_mode=False)
    assert (tmp_path / "gait_statistics.png").stat().st_size > 10_000
    runs = json.loads((tmp_path / "gait_statistics.json").read_text())["runs"]
    assert set(runs) == {"dataset", "vae_swing_0.5", "vae_swing_0.25"}
    for run in runs.values():
        for block in ("zmp_distance_m", "swing_s", "full_support_s"):
            assert run[block]["n"] > 0
            assert all(math.isfinite(v) for v in run[block].values())
    assert abs(runs["dataset"]["zmp_distance_m"]["median"]) < 1e-3
    assert runs["dataset"]["swing_s"]["median"] > 0.45  # the dataset's 0.5 s swing
    fast, slow = runs["vae_swing_0.25"]["swing_s"], runs["vae_swing_0.5"]["swing_s"]
    assert fast["median"] < slow["median"] - 0.1
    assert abs(fast["median"] - 0.25) < 0.05
