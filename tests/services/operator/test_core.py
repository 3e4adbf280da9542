import math

import msgpack
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vaeloco.services.operator.core import OperatorCore, RateLimits
from vaeloco.services.operator.envelope import GaitEnvelope
from vaeloco.shared.messages import GaitOverride, GaitParams, MessageError


def settle(core: OperatorCore, seconds: float, now_s: float = 0.0, dt_s: float = 0.02) -> float:
    for _ in range(round(seconds / dt_s)):
        now_s += dt_s
        core.tick(now_s, dt_s)
    return now_s


def test_partial_updates_change_only_their_fields():
    core = OperatorCore()
    core.apply_request(msgpack.packb({"amplitude": 1.5}))
    target = core.apply_request(b'{"swing_s": 0.25, "vx": 0.3}')
    assert target.swing_s == 0.25 and target.vx == 0.3
    assert target.stance_s == GaitParams().stance_s and target.amplitude == 1.5
    settle(core, 3.0)
    assert core.gait.amplitude == 1.5 and core.gait.swing_s == 0.25 and core.gait.vx == 0.3


def test_effective_gait_ramps_no_faster_than_the_limits():
    core = OperatorCore(limits=RateLimits(vx=0.5))
    core.apply_request(b'{"vx": 1.0, "amplitude": 1.5}')
    values = []
    for i in range(1, 151):
        core.tick(0.02 * i, 0.02)
        values.append(core.gait.vx)
    steps = [b - a for a, b in zip([0.0] + values, values, strict=False)]
    assert max(steps) <= 0.5 * 0.02 + 1e-12
    assert values[-1] == 1.0 and values[49] == pytest.approx(0.5)


def test_override_patches_swing_then_expires():
    core = OperatorCore(GaitParams(swing_s=0.25))
    core.apply_override(GaitOverride(seq=0, swing_s=0.125, expiry_s=1.5), now_s=0.0)
    now = settle(core, 1.0)
    assert core.gait.swing_s == 0.125
    settle(core, 1.0, now)
    assert core.gait.swing_s == 0.25 and not core.override_active(2.0)


def test_a_target_outside_the_envelope_is_refused_and_changes_nothing():
    envelope = GaitEnvelope(swing_s=(0.15, 0.5), moving_swing_max_s=0.5, stance_s=(0.0, 0.2),
                            amplitude=(1.0, 2.0),
                            vx_max_mps=0.5, vy_max_mps=0.2, wz_max_radps=0.5, source="a test")
    core = OperatorCore(GaitParams(swing_s=0.25, amplitude=1.5), envelope=envelope)
    before = core.target
    for request in (b'{"amplitude": 2.5}', b'{"swing_s": 0.1}', b'{"vx": -0.6}',
                    b'{"amplitude": 0.5}', b'{"stance_s": 0.3, "wz": 0.6}'):
        with pytest.raises(MessageError, match="gait envelope"):
            core.apply_request(request)
        assert core.target is before
    core.apply_request(b'{"swing_s": 0.15, "vx": 0.5, "vy": -0.2, "wz": 0.5}')
    assert core.target.swing_s == 0.15 and core.target.vx == 0.5
    core.apply_request(b'{"amplitude": 0}')  # the stand is always inside
    assert core.target.amplitude == 0.0


@settings(max_examples=200, deadline=None)
@given(st.dictionaries(st.sampled_from(["swing_s", "stance_s", "vx", "wz", "bogus"]),
                       st.one_of(st.floats(), st.text(max_size=3), st.booleans(), st.none()),
                       min_size=1, max_size=4))
def test_a_bad_request_is_rejected_whole_and_changes_nothing(fields):
    core = OperatorCore(GaitParams(amplitude=1.5))  # walking: a twist alone is valid
    before = core.target
    payload = msgpack.packb(fields)
    ranges = GaitParams.field_specs()
    valid = all(name in ranges and isinstance(v, float) and math.isfinite(v)
                and ranges[name].low <= v <= ranges[name].high for name, v in fields.items())
    if valid:
        core.apply_request(payload)
        assert all(getattr(core.target, n) == v for n, v in fields.items())
    else:
        with pytest.raises(MessageError):
            core.apply_request(payload)
        assert core.target is before


def test_a_twist_on_a_standing_robot_is_refused_and_changes_nothing():
    core = OperatorCore()  # amplitude 0: standing
    before = core.target
    with pytest.raises(ValueError, match="twist needs steps"):
        core.apply_request(b'{"vx": 0.3}')
    assert core.target == before
    walking = core.apply_request(b'{"vx": 0.3, "amplitude": 1.5}')  # both at once: walks
    assert walking.vx == 0.3 and walking.amplitude == 1.5


def test_coming_to_stand_brings_the_twist_to_zero():
    core = OperatorCore()
    core.apply_request(b'{"amplitude": 1.5, "vx": 0.3, "wz": 0.4}')
    settle(core, 3.0)
    stand = core.apply_request(b'{"amplitude": 0}')
    assert (stand.vx, stand.vy, stand.wz, stand.amplitude) == (0.0, 0.0, 0.0, 0.0)
    settle(core, 3.0, now_s=3.0)
    assert core.gait.vx == 0.0 and core.gait.wz == 0.0
