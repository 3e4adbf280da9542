"""`vaeloco paper transfer --quick`: ANYmal B and C recorded in real time and in lockstep by
`vaeloco up`, the monitor's KL and reconstruction compared; lockstep never misses a deadline."""

import json
import math
from pathlib import Path

from vaeloco.paper.cli import paper


def test_quick_transfer(tmp_path):
    paper(["transfer", "--quick", "--out", str(tmp_path)], standalone_mode=False)
    assert (tmp_path / "transfer.png").stat().st_size > 20_000
    result = json.loads((tmp_path / "transfer.json").read_text())
    assert set(result["runs"]) == {f"{robot} {mode}" for robot in ("anymal_b", "anymal_c")
                                   for mode in ("realtime", "lockstep")}
    for run in result["runs"].values():
        assert run["samples"] > 100, run  # ELBO samples while trotting
        assert math.isfinite(run["kl_median"]) and math.isfinite(run["recon_median"])
        assert Path(run["mcap"]).exists()
        if run["mode"] == "lockstep":
            assert run["deadline_misses"] == 0, run
    for test in result["mann_whitney_u"].values():
        assert 0.0 <= test["kl"]["p"] <= 1.0 and 0.0 <= test["recon"]["p"] <= 1.0
