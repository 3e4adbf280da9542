"""``vaeloco calibrate`` on a copy of the shipped model (short walks; the shipped calibration is
2 minutes): the file beside the checkpoint, one threshold per walking mode, what the monitor then
loads. The expert walks (the cheaper planner: calibration does not depend on who plans)."""

from __future__ import annotations

import json
import shutil

import pytest

from vaeloco.calibrate import calibrate
from vaeloco.services.monitor.core import MonitorConfig, MonitorCore, threshold_for
from vaeloco.shared.model_paths import DEFAULT_MODEL


@pytest.fixture(scope="module")
def model_copy(tmp_path_factory):
    folder = tmp_path_factory.mktemp("model")
    shutil.copy(DEFAULT_MODEL, folder / "model.pt")
    return folder / "model.pt"


def test_calibration_writes_one_threshold_per_walking_mode_and_the_monitor_uses_it(model_copy):
    first = calibrate(minutes=0.05, planner="expert", model_path=model_copy, progress=False)
    path = model_copy.parent / "monitor.json"
    assert first["path"] == str(path) and path.exists()
    stats = first["stats"]["elbo"]
    assert first["samples"] >= 0.95 * (3.0 - 1.4) * 200  # armed after 0.4 + 1.0 s, 200 Hz
    assert stats["min"] <= stats["p50"] <= stats["max"] < first["threshold"]
    assert first["threshold"] == pytest.approx(1.2 * stats["max"], abs=0.1)
    assert first["planner"] == "expert" and first["walking"]["gait"]["swing_s"] == 0.5
    second = calibrate(minutes=0.05, planner="expert", model_path=model_copy, swing_s=0.25,
                       progress=False)
    data = json.loads(path.read_text())
    assert [m["walking"]["gait"]["swing_s"] for m in data["modes"]] == [0.25, 0.5]
    # A faster cadence than the training trot's is less likely under the model.
    assert second["stats"]["elbo"]["p50"] > first["stats"]["elbo"]["p50"]
    core = MonitorCore(MonitorConfig(model_path=model_copy), "anymal_b")
    assert core.threshold_source == "monitor.json"
    assert threshold_for(core.threshold_modes, 0.5) == first["threshold"]
    assert threshold_for(core.threshold_modes, 0.3) == second["threshold"]


def test_in_place_and_moving_modes_are_kept_apart_and_chosen_by_the_commanded_twist(tmp_path):
    """A calibration walking in place and one with twist commands at the same swing are two
    modes; the monitor takes the moving one only while a twist is commanded."""
    from vaeloco.loops import WalkConfig, walk_loop
    from vaeloco.shared.messages import GaitParams

    model_copy = tmp_path / "model.pt"
    shutil.copy(DEFAULT_MODEL, model_copy)
    in_place = calibrate(minutes=0.05, planner="expert", model_path=model_copy, swing_s=0.4,
                         commands="none", progress=False)
    moving = calibrate(minutes=0.05, planner="expert", model_path=model_copy, swing_s=0.4,
                       commands="random", progress=False)
    data = json.loads((model_copy.parent / "monitor.json").read_text())
    kinds = [m["walking"]["commands"] for m in data["modes"]
             if m["walking"]["gait"]["swing_s"] == 0.4]
    assert sorted(kinds) == ["none", "random"]
    assert in_place["threshold"] != moving["threshold"]
    core = MonitorCore(MonitorConfig(model_path=model_copy), "anymal_b")
    assert threshold_for(core.threshold_modes, 0.4, moving=False) == in_place["threshold"]
    assert threshold_for(core.threshold_modes, 0.4, moving=True) == moving["threshold"]
    # The core switches with the operator's gait, measured on a real state stream.
    loop = walk_loop(WalkConfig(planner="expert", model_path=model_copy))
    state = loop.state
    core.step(state, GaitParams(swing_s=0.4, amplitude=1.0))
    assert core.threshold == in_place["threshold"]
    loop.step()
    core.step(loop.state, GaitParams(swing_s=0.4, amplitude=1.0, vx=0.3))
    assert core.threshold == moving["threshold"]
    # Back in place: the moving threshold holds while the window still sees the moving gait.
    stopped_t = float(loop.state.t)
    thresholds = []
    while loop.state.t < stopped_t + 1.5:
        loop.step()
        core.step(loop.state, GaitParams(swing_s=0.4, amplitude=1.0))
        thresholds.append((float(loop.state.t) - stopped_t, core.threshold))
    assert all(th == moving["threshold"] for t, th in thresholds if t < 0.9)
    assert thresholds[-1][1] == in_place["threshold"]
