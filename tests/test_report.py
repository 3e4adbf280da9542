"""``vaeloco report`` on a real (short) VAE walk written with the recorder's own MCAP writer."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from vaeloco import gait_metrics
from vaeloco.cli import main
from vaeloco.loops import vae_loop
from vaeloco.report import load_run, report
from vaeloco.services.recorder.mcap_log import McapLogWriter
from vaeloco.shared.clock import TICK_S
from vaeloco.shared.keys import Keys
from vaeloco.shared.messages import encode

SECONDS = 6.0


@pytest.fixture(scope="module")
def run_log(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("report") / "walk.mcap"
    keys = Keys("anymal_b")
    loop = vae_loop("anymal_b")
    loop.request(swing_s=0.5, stance_s=0.075, amplitude=loop.planner.latent.drive_amplitude,
                 vx=0.2)
    writer = McapLogWriter(path, "anymal_b")
    log_ns = 0
    gait = None
    for _ in range(round(SECONDS * 400)):
        tick = loop.step()
        state, plan = tick.state, tick.plan
        if loop.operator.gait != gait:
            gait = loop.operator.gait
            writer.write(keys.gait, encode(gait), log_ns)
        writer.write(keys.state, encode(state), log_ns + 1)
        latent = loop.planner.latent_message(plan.seq)
        if latent is not None:
            writer.write(keys.latent, encode(latent), log_ns + 2)
        log_ns += 2_500_000
    writer.close()
    return path


def test_report_writes_the_plots_and_measured_numbers(run_log: Path, tmp_path: Path) -> None:
    out, summary = report(run_log, tmp_path / "report")
    for name in ("gait_diagram.png", "durations.png", "twist.png", "latent.png", "summary.json"):
        assert (out / name).stat().st_size > 200, name
    run = load_run(run_log)
    swings = gait_metrics.swing_durations_s(run.states["contact"], TICK_S)
    assert summary["swings"] == swings.size > 6
    assert summary["states"] == round(SECONDS * 400)
    # The gait in effect follows the operator's rate-limited ramp to the request.
    assert run.gait["vx"][0] < run.gait["vx"][-1] == pytest.approx(0.2)
    rows = {row["swing_s"]: row for row in summary["by_commanded_swing"]}
    assert rows[0.5]["measured_swing_median_s"] == pytest.approx(np.median(swings), abs=0.01)
    assert summary["latent"]["samples"] > 0.9 * (SECONDS - 0.4) * 400
    assert json.loads((out / "summary.json").read_text()) == summary


def test_report_cli_and_a_log_without_states(run_log: Path, tmp_path: Path) -> None:
    result = CliRunner().invoke(main, ["report", str(run_log), "--out", str(tmp_path / "r")])
    assert result.exit_code == 0, result.output
    assert "swing_s 0.5000: measured median" in result.output
    empty = tmp_path / "empty.mcap"
    McapLogWriter(empty, "anymal_b").close()
    result = CliRunner().invoke(main, ["report", str(empty)])
    assert result.exit_code != 0 and "no vaeloco sim/state channel" in result.output
