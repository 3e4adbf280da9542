"""The VAE planner's latent recipe: in ``paper`` mode it overwrites z[d] and nothing else (the
encoder's posterior mean gives every other dim, §III-B); in ``quadrature`` mode z[d] and the phase
dims. Measured on the shipped checkpoint in closed loop (lockstep), tick by tick."""

from __future__ import annotations

import numpy as np
import pytest

from vaeloco.closed_loop import ClosedLoop
from vaeloco.loops import vae_loop
from vaeloco.services.planner.vae_planner import VaePlannerConfig
from vaeloco.shared.latent_phase import LatentPhase
from vaeloco.shared.messages import PlannerLatent, decode, encode

WALK_S = 3.0


def overwritten_dims(recipe: str) -> tuple[set[int], ClosedLoop, list[PlannerLatent]]:
    """The dims in which the decoded latent differed from the encoder's output, over a walk."""
    loop = vae_loop("anymal_b", planner_config=VaePlannerConfig(recipe=recipe))
    loop.request(amplitude=loop.planner.latent.drive_amplitude, swing_s=0.3)
    changed: set[int] = set()
    messages = []
    for _ in range(int(WALK_S * 400)):
        loop.step()
        planner = loop.planner
        if planner.last_z_written is None:
            continue
        diff = planner.last_z_written - planner.last_z_encoded
        changed |= set(np.flatnonzero(np.abs(diff) > 1e-12).tolist())
        message = planner.latent_message(seq=len(messages) + 1)
        messages.append(decode(encode(message), PlannerLatent))
    assert loop.fall_reason() is None
    return changed, loop, messages


def test_paper_recipe_writes_the_drive_dim_only() -> None:
    changed, loop, messages = overwritten_dims("paper")
    assert changed == {loop.planner.latent.drive_dim}
    assert loop.planner.written_dims == (loop.planner.latent.drive_dim,)
    assert {m.recipe for m in messages} == {"paper"}
    # what the log carries is the encoder's own output, not the written latent
    last = messages[-1]
    np.testing.assert_allclose(last.z_encoded, loop.planner.last_z_encoded)
    assert not np.allclose(last.z_encoded[last.drive_dim], loop.planner.last_z_written[
        last.drive_dim])


def test_quadrature_recipe_writes_the_drive_and_phase_dims() -> None:
    changed, loop, messages = overwritten_dims("quadrature")
    phase_dims = set(LatentPhase.from_latent(loop.planner.latent).dims)
    assert phase_dims and changed == {loop.planner.latent.drive_dim} | phase_dims
    assert {m.recipe for m in messages} == {"quadrature"}


def test_unknown_recipe_is_refused() -> None:
    with pytest.raises(ValueError, match="recipe"):
        VaePlannerConfig(recipe="oscillator")
