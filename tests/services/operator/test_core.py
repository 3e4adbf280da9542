import math

import msgpack
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.operator.core import OperatorCore
from shared.messages import GaitParams, MessageError


def test_partial_updates_change_only_their_fields():
    core = OperatorCore()
    gait = core.apply_request(b'{"swing_s": 0.25, "vx": 0.3}')
    assert gait.swing_s == 0.25 and gait.vx == 0.3
    assert gait.stance_s == GaitParams().stance_s
    core.apply_request(msgpack.packb({"amplitude": 1.5}))
    assert core.gait.amplitude == 1.5 and core.gait.swing_s == 0.25


@settings(max_examples=200, deadline=None)
@given(st.dictionaries(st.sampled_from(["swing_s", "stance_s", "vx", "wz", "bogus"]),
                       st.one_of(st.floats(), st.text(max_size=3), st.booleans(), st.none()),
                       min_size=1, max_size=4))
def test_a_bad_request_is_rejected_whole_and_changes_nothing(fields):
    core = OperatorCore()
    before = core.gait
    payload = msgpack.packb(fields)
    ranges = GaitParams.field_specs()
    valid = all(name in ranges and isinstance(v, float) and math.isfinite(v)
                and ranges[name].low <= v <= ranges[name].high for name, v in fields.items())
    if valid:
        core.apply_request(payload)
        assert all(getattr(core.gait, n) == v for n, v in fields.items())
    else:
        with pytest.raises(MessageError):
            core.apply_request(payload)
        assert core.gait is before
