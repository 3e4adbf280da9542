"""Every combination of the operator's range limits walks (the shipped model's measured gait
envelope, lockstep, the whole walking system of ``vaeloco up``). A twist at amplitude 0:
tests/services/operator/test_stand_semantics.py."""

import pytest

from vaeloco.closed_loop import MIN_BASE_HEIGHT_M
from vaeloco.envelope import CornerRunConfig, measure
from vaeloco.services.operator.envelope import envelope_for
from vaeloco.shared.model_paths import DEFAULT_MODEL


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
