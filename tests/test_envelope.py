"""Every combination of the operator's range limits walks (the shipped model's measured gait
envelope, lockstep, the whole walking system of ``vaeloco up``). A twist at amplitude 0:
tests/services/operator/test_stand_semantics.py."""

import dataclasses

import pytest

from vaeloco.closed_loop import MIN_BASE_HEIGHT_M
from vaeloco.envelope import CornerRunConfig, measure
from vaeloco.services.operator.envelope import envelope_for
from vaeloco.services.planner.recipe import Deviations
from vaeloco.shared.model_paths import DEFAULT_MODEL, ORIGINAL_MODEL


@pytest.mark.timeout(1200)
def test_every_corner_of_the_shipped_envelope_walks():
    envelope, warning = envelope_for("vae", DEFAULT_MODEL, "quadrature")
    assert warning is None
    # Shorter than `vaeloco envelope`'s runs (BENCHMARKS.md): a second of nominal trot, two at
    # the corner (at least one whole gait cycle at the slowest corner). Not shorter: from half a
    # second of trot the corner swing 0.35 / stance 0.2 / amplitude 1.8 / vx -0.4 / vy -0.15 /
    # wz 0.5 put the LH shank on the ground at 3.69 s (2026-12-21).
    config = CornerRunConfig(model_path=DEFAULT_MODEL, nominal_s=1.0, hold_s=2.0)
    results = measure(envelope, config, workers=2, progress=False)
    fell = [r for r in results if not r.walked]
    assert not fell, "\n".join(f"{r.gait}: {r.fell} at {r.fell_at_s:.2f} s" for r in fell)
    assert min(r.lowest_base_m for r in results) > MIN_BASE_HEIGHT_M + 0.05
    moving = [r for r in results if r.gait["vx"] > 0.0]
    assert all(r.vx_mps > 0.0 for r in moving)  # it walks where it is told, not just stands


# The shipped 125/256 as its card runs it (models/anymal_b_l125_w256/card.md).
ORIGINAL_SET_UP = Deviations(cadence_map=True, twist_feedback_per_s=1.0,
                             stand_at_zero_amplitude=True)


@pytest.mark.timeout(900)
def test_the_125_256_envelope_walks_at_its_fastest_swing_highest_step_and_stance_0():
    """Its measured envelope (BENCHMARKS.md, "An envelope for the shipped 125/256") at the
    corners where the wider candidates fell: the fastest swing at stance 0 and the highest
    amplitude, all eight twist signs (the whole envelope's 69 corners: `vaeloco envelope`)."""
    envelope, warning = envelope_for("vae", ORIGINAL_MODEL, "paper", ORIGINAL_SET_UP)
    assert warning is None
    fastest, highest = envelope.swing_s[0], envelope.amplitude[1]
    hardest = dataclasses.replace(envelope, swing_s=(fastest, fastest),
                                  moving_swing_max_s=fastest, stance_s=(0.0, 0.0),
                                  amplitude=(highest, highest))
    config = CornerRunConfig(model_path=ORIGINAL_MODEL, recipe="paper",
                             deviations=ORIGINAL_SET_UP, nominal_s=1.0, hold_s=2.0)
    results = measure(hardest, config, workers=2, progress=False)
    assert len(results) >= 8
    fell = [r for r in results if not r.walked]
    assert not fell, "\n".join(f"{r.gait}: {r.fell} at {r.fell_at_s:.2f} s" for r in fell)
    assert min(r.lowest_base_m for r in results) > MIN_BASE_HEIGHT_M + 0.05
    forward = [r for r in results if r.gait["vx"] > 0.0]
    assert all(r.vx_mps > 0.1 for r in forward)  # it walks where it is told, not just stands
