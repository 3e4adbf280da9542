"""Detection and response in closed loop (sim + VAE planner + WBC + operator + monitor cores, one
process, lockstep) with the threshold calibrated beside the shipped model (``monitor.json``).

The VAE planner walks at the paper's swing of 0.25 s (§V-H), monitored with the planner's own
model, whose calibration was made walking in place at that swing with seed 0; these runs use
other seeds. The 2-minute nominal walk and the sweep for the smallest detected push are in
``bench/monitor.py``.
"""

from __future__ import annotations

import numpy as np
import pytest

from vaeloco.calibrate import nominal_walk
from vaeloco.loops import WalkConfig, walk_loop
from vaeloco.services.monitor.core import (
    DEFAULT_MODEL,
    MonitorConfig,
    load_calibration,
    threshold_for,
)
from vaeloco.shared.clock import CONTROL_RATE_HZ

MODEL = DEFAULT_MODEL
PUSH_N = 250.0  # lateral, 0.1 s: the bench's smallest push detected within 50 ms in every phase
PUSH_AT_TICK = 1200  # 3 s: walking, the monitor armed


@pytest.fixture(scope="module")
def calibration() -> dict:
    data = load_calibration(MODEL)
    if data is None:
        pytest.fail("no monitor.json beside the default model: run `vaeloco calibrate`")
    return data


def test_calibration_is_for_the_shipped_model_and_above_nominal(calibration):
    from vaeloco.services.monitor.core import file_sha256

    assert calibration["model_sha256"] == file_sha256(MODEL)
    for mode in calibration["modes"]:
        assert mode["threshold"] > mode["stats"]["elbo"]["max"]
        assert mode["walking"]["minutes"] >= 2.0


def test_no_event_in_nominal_walking_with_other_seed(calibration):
    loop = walk_loop(WalkConfig(planner="vae", seed=3, model_path=MODEL))
    walk = nominal_walk(loop, seconds=12.0, seed=3, commands="none")
    assert walk["fell"] is None
    assert walk["elbo"].size > 0.9 * (12.0 - 1.4) * CONTROL_RATE_HZ / 2
    assert loop.monitor.threshold_source.startswith("monitor.json")
    assert walk["elbo"].max() < loop.monitor.threshold
    assert walk["events"] == [] and loop.overrides == 0


def test_a_push_is_detected_within_50_ms_and_the_operator_halves_the_swing_for_1_5_s(
        calibration):
    loop = walk_loop(WalkConfig(planner="vae", seed=1, model_path=MODEL,
                                monitor=MonitorConfig(respond=True)))
    nominal_swing_s = loop.gait0.swing_s
    threshold = threshold_for(loop.monitor.threshold_modes, nominal_swing_s)
    elbo_before, elbo_after, swing, events = [], [], [], []
    onset_k = None
    for i in range(PUSH_AT_TICK + round(2.5 * CONTROL_RATE_HZ)):
        if i == PUSH_AT_TICK:
            onset_k = loop.state.k
            loop.push(np.array([0.0, PUSH_N, 0.0]), 0.1)
        record = loop.step()
        assert record.fell is None, record.fell
        sample = record.monitor.sample
        if sample is not None and sample.armed:
            (elbo_after if onset_k is not None else elbo_before).append(sample.elbo)
        if record.monitor.event is not None:
            events.append(record.monitor.event)
        swing.append((record.state.k, record.gait.swing_s))
    assert loop.monitor.threshold == threshold
    assert max(elbo_before) < threshold < max(elbo_after)
    starts = [e for e in events if e.kind == "start"]
    assert starts and all(e.k >= onset_k for e in starts)
    latency_s = (starts[0].k - onset_k) / CONTROL_RATE_HZ
    assert latency_s <= 0.050, f"detected {1e3 * latency_s:.1f} ms after the push started"
    assert loop.overrides == 1
    # The operator merged the override: swing halved within 0.15 s (its rate limit), held, and
    # back to nominal after the 1.5 s expiry.
    k0 = starts[0].k
    swings = dict(swing)
    assert swings[k0 + round(0.15 * CONTROL_RATE_HZ)] == pytest.approx(0.5 * nominal_swing_s)
    assert swings[k0 + round(1.45 * CONTROL_RATE_HZ)] == pytest.approx(0.5 * nominal_swing_s)
    assert swings[k0 + round(1.8 * CONTROL_RATE_HZ)] == pytest.approx(nominal_swing_s)
    assert not loop.operator.override_active(loop.t_s)
