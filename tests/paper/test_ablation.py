"""`vaeloco paper ablation --quick`: Table I's machinery on two tiny cells (latent 6, widths 32
and 64, 200 steps on a fresh 30 s dataset), each judged in closed loop at the dataset's cadence.

Whether a cell walks is not asserted: at this budget it does not (the full grid's verdicts are in
REPRODUCTION.md). What must hold whatever the budget: every cell was trained to the budget and
driven in a real closed loop, its numbers are finite, and a second run takes the judged cells as
they are instead of training them again."""

import json
import math

from vaeloco.paper.cli import paper


def test_quick_ablation_trains_judges_and_resumes(tmp_path):
    paper(["ablation", "--quick", "--out", str(tmp_path)], standalone_mode=False)
    assert (tmp_path / "ablation.png").stat().st_size > 10_000
    table = json.loads((tmp_path / "ablation.json").read_text())
    assert [c["name"] for c in table["cells"]] == ["l6_w32", "l6_w64"]
    for cell in table["cells"]:
        assert cell["steps"] == 200 and cell["source"] == "trained here"
        assert math.isfinite(cell["val_total"]) and 0.0 <= cell["val_contact_accuracy"] <= 1.0
        (row,) = cell["judged"]["paper"]["rows"]
        assert row["swing_s"] == 0.5
        # a real closed loop ran: the base height was measured, and a fall was reported or not
        assert 0.0 < row["min_height_m"] < 0.7
        assert cell["judged"]["paper"]["walks"] == (row["walks"] is True)
    assert "| 6 × 64 | F |" in (tmp_path / "ablation.md").read_text()
    judged = {c["name"]: (tmp_path / c["name"] / "cell.json").stat().st_mtime_ns
              for c in table["cells"]}
    paper(["ablation", "--quick", "--out", str(tmp_path)], standalone_mode=False)
    assert judged == {name: (tmp_path / name / "cell.json").stat().st_mtime_ns
                      for name in judged}
