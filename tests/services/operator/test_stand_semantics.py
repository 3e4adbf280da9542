"""Amplitude 0 means standing, in closed loop: a twist sent to a standing robot is refused and the
robot's trajectory is that of a run without it (measured from the sim, lockstep)."""

import numpy as np
import pytest

from vaeloco.loops import vae_loop


def stand(seconds: float, twist_at_tick: int | None) -> np.ndarray:
    loop = vae_loop("anymal_b")
    positions = []
    for k in range(round(seconds * 400)):
        if k == twist_at_tick:
            with pytest.raises(ValueError, match="twist needs steps"):
                loop.request(vx=0.3)
        loop.step()
        positions.append(np.array(loop.state.base_pos_world))
    assert loop.fall_reason() is None
    return np.array(positions)


def test_a_twist_at_amplitude_0_changes_nothing_and_the_robot_stands():
    with_twist = stand(4.0, twist_at_tick=400)
    without = stand(4.0, twist_at_tick=None)
    # the same run to solver round-off (a twist that got through moves the base by centimetres)
    np.testing.assert_allclose(with_twist, without, rtol=0, atol=1e-4)
    assert with_twist[:, 2].min() > 0.4
