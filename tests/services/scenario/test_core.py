"""The scenario core: steps released once, in order, by robot time; bad steps refused."""

from __future__ import annotations

import json

import pytest

from vaeloco.services.operator.core import OperatorCore
from vaeloco.services.scenario.core import (
    ScenarioCore,
    ScenarioStep,
    duration_s,
    scenario_steps,
    square,
)


def test_steps_are_released_once_when_their_time_comes():
    core = ScenarioCore([ScenarioStep(1.0, {"vx": 0.1}), ScenarioStep(2.0, {"vx": 0.2}),
                         ScenarioStep(2.0, {"wz": 0.3})])
    assert core.due(0.99) == []
    assert [s.request for s in core.due(1.0)] == [{"vx": 0.1}]
    assert core.due(1.5) == []
    assert [s.request for s in core.due(5.0)] == [{"vx": 0.2}, {"wz": 0.3}]
    assert core.done and core.due(10.0) == []


def test_out_of_order_or_invalid_steps_are_refused():
    with pytest.raises(ValueError, match="time order"):
        ScenarioCore([ScenarioStep(2.0, {"vx": 0.1}), ScenarioStep(1.0, {"vx": 0.2})])
    with pytest.raises(ValueError, match="swing_s"):
        ScenarioCore([ScenarioStep(1.0, {"swing_s": 5.0})])
    with pytest.raises(ValueError, match="unknown"):
        ScenarioCore([ScenarioStep(1.0, {"speed": 1.0})])


def test_the_square_walks_four_sides_and_ends_standing():
    steps = square(amplitude=1.5)
    core = ScenarioCore(steps)  # every step passes the operator's validation
    operator = OperatorCore()
    for step in steps:
        operator.apply_request(json.dumps(step.request).encode())
    assert operator.target.amplitude == 0.0 and operator.target.vx == 0.0
    turns = [s for s in steps if s.request.get("wz", 0.0) > 0.0]
    walks = [s for s in steps if s.request.get("vx", 0.0) > 0.0]
    assert len(turns) == 4 and len(walks) == 4
    assert duration_s(steps) > steps[-1].t_s
    assert not core.done
    assert scenario_steps("none", 1.5) == []
    with pytest.raises(ValueError, match="unknown scenario"):
        scenario_steps("circle", 1.5)


def test_a_push_step_is_a_valid_push_within_the_sims_limits():
    from vaeloco.services.scenario.core import PUSH_FORCE_N, push
    from vaeloco.services.sim.push_limits import PUSH_LIMITS

    pushes = [s for s in push(amplitude=1.5) if s.push is not None]
    assert len(pushes) == 1
    message = pushes[0].push_message()
    assert message.force_world.tolist() == [0.0, PUSH_FORCE_N, 0.0]
    assert not message.fall_test
    assert PUSH_LIMITS["anymal_b"].horizontal_force_limit_n(message.duration_s) >= PUSH_FORCE_N
    with pytest.raises(ValueError, match="force_world"):
        ScenarioCore([ScenarioStep(1.0, push={"force_world": [0.0, 1e9, 0.0],
                                              "duration_s": 0.1})])
    with pytest.raises(ValueError, match="a request or a push"):
        ScenarioCore([ScenarioStep(1.0, {"vx": 0.1}, push={"force_world": [0, 1, 0],
                                                           "duration_s": 0.1})])
