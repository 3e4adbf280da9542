"""`vaeloco paper transfer --quick`: ANYmal B and C recorded in real time and in lockstep by
`vaeloco up`, the monitor's KL and reconstruction compared; lockstep never misses a deadline.

What a real-time run measures depends on the machine's load (a busy CI machine can starve the
monitor of every sample): it must be recorded, and its numbers are checked only where the
monitor produced samples; the lockstep runs must measure the same whatever the load."""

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
        assert Path(run["mcap"]).exists() and run["ticks"] > 8 * 400 * 0.9, run
        if run["mode"] == "lockstep" or run["samples"] > 0:
            assert math.isfinite(run["kl_median"]) and math.isfinite(run["recon_median"]), run
        if run["mode"] == "lockstep":
            assert run["samples"] > 100 and run["deadline_misses"] == 0, run
    lockstep = result["mann_whitney_u"]["lockstep"]
    assert 0.0 <= lockstep["kl"]["p"] <= 1.0 and 0.0 <= lockstep["recon"]["p"] <= 1.0
