"""ANYmal C walks with the ANYmal B model, no retraining (paper §V-I), lockstep in one process.

Torques enter the features divided by each robot's torque limit (shared.features) and the WBC
runs C's own model; the planner is the B checkpoint as shipped. Measured from the sim's
RobotState: no fall in 15 s at each cadence (swing 0.25 and 0.15 s), diagonal trot, swing durations.
"""

from __future__ import annotations

import multiprocessing as mp

import numpy as np
import pytest

from vaeloco import gait_metrics
from vaeloco.loops import vae_loop
from vaeloco.shared.clock import TICK_S

DT_S = TICK_S
WALK_S = 15.0
SETTLE_S = 4.0  # the window fills, the cadence ramps from the dataset's


SWINGS_S = (0.25, 0.15)


def walk(swing_s: float) -> dict:
    """WALK_S of ANYmal C at ``swing_s`` with the B model: contacts and heights, or the fall."""
    loop = vae_loop("anymal_c")
    assert "anymal_b" in str(loop.planner.config.model_path)
    loop.request(swing_s=swing_s, stance_s=0.075, amplitude=loop.planner.latent.drive_amplitude)
    contact, height = [], []
    while loop.state.t < WALK_S - 1e-9:
        state = loop.step().state
        contact.append(state.contact)
        height.append(state.base_pos_world[2])
        fell = loop.fall_reason()
        if fell is not None:
            return {"fell": f"{fell} at t = {loop.state.t:.2f} s"}
    return {"fell": None, "contact": np.array(contact), "height": np.array(height)}


@pytest.fixture(scope="module")
def walks() -> dict[float, dict]:
    """Both cadences side by side in two worker processes."""
    with mp.get_context("spawn").Pool(2) as pool:
        return dict(zip(SWINGS_S, pool.map(walk, SWINGS_S), strict=True))


@pytest.mark.parametrize("swing_s", SWINGS_S)
def test_anymal_c_walks_15_s_with_the_anymal_b_model(swing_s: float, walks) -> None:
    result = walks[swing_s]
    assert result["fell"] is None, result["fell"]
    height = result["height"]
    contact = result["contact"][round(SETTLE_S / DT_S):]
    swings = gait_metrics.swing_durations_s(contact, DT_S)
    pair_a = (contact[:, 0] > 0.5) == (contact[:, 3] > 0.5)
    print(f"ANYmal C, B model, swing {swing_s} s: measured median {np.median(swings):.4f} s "
          f"(n {swings.size}), base height {min(height):.3f}-{max(height):.3f} m, "
          f"pair A in phase {pair_a.mean():.3f}")
    assert min(height) > 0.4
    assert swings.size > 0.8 * 4 * (WALK_S - SETTLE_S) / (2 * (swing_s + 0.075))
    assert np.median(swings) == pytest.approx(swing_s, rel=0.15)
    assert pair_a.mean() > 0.85
