"""The touchdown gate on contact sequences: early and late touchdowns, lift-off chatter."""

from __future__ import annotations

import numpy as np
import pytest

from vaeloco.services.wbc.contact_gate import TouchdownGate

MIN_AIR = 5


def run(planned: list[int], touching: list[int], leg: int = 0) -> list[bool]:
    """Stance of one leg (the other three planned and measured in stance) tick by tick."""
    gate = TouchdownGate(MIN_AIR)
    out = []
    for p, t in zip(planned, touching, strict=True):
        plan = np.ones(4, dtype=bool)
        contact = np.ones(4)
        plan[leg], contact[leg] = bool(p), float(t)
        stance = gate.update(plan, contact)
        assert stance[np.arange(4) != leg].all()
        out.append(bool(stance[leg]))
    return out


def test_planned_schedule_followed_when_the_feet_do_what_the_plan_says():
    planned = [1] * 3 + [0] * 10 + [1] * 5
    assert run(planned, planned) == [bool(p) for p in planned]


def test_early_touchdown_is_stance_until_the_planned_stance():
    planned = [1] * 2 + [0] * 12 + [1] * 3
    touching = [1] * 2 + [0] * 7 + [1] * 8  # lands 5 ticks before the plan says so
    stance = run(planned, touching)
    assert stance[2:9] == [False] * 7  # swinging
    assert all(stance[9:])  # stance from the measured touchdown on


def test_contact_during_lift_off_does_not_count_as_a_touchdown():
    planned = [1] * 2 + [0] * 12
    touching = [1] * 4 + [0, 1, 0] + [0] * 7  # the foot drags, chatters, then leaves
    assert not any(run(planned, touching)[2:])


def test_late_touchdown_is_swing_until_the_foot_measures_contact():
    planned = [1] * 2 + [0] * 10 + [1] * 8
    touching = [1] * 2 + [0] * 14 + [1] * 4  # still in the air 4 ticks into planned stance
    stance = run(planned, touching)
    assert stance[12:16] == [False] * 4
    assert all(stance[16:])


def test_a_late_foot_just_above_the_ground_stays_stance():
    """Tracking lag leaves a foot a few mm up at its planned touchdown: still stance."""
    gate = TouchdownGate(MIN_AIR, late_height_m=0.02)
    plan = np.ones(4, dtype=bool)
    contact = np.ones(4)
    plan[0], contact[0] = False, 0.0
    for _ in range(10):
        gate.update(plan, contact, np.array([0.05, 0.0, 0.0, 0.0]))
    plan[0] = True
    assert gate.update(plan, contact, np.array([0.005, 0.0, 0.0, 0.0]))[0]
    assert not gate.update(plan, contact, np.array([0.05, 0.0, 0.0, 0.0]))[0]
    assert gate.late[0]


def test_a_short_loss_of_contact_in_stance_keeps_the_stance():
    planned = [1] * 20
    touching = [1] * 5 + [0] * (MIN_AIR - 1) + [1] * (11 - MIN_AIR + 5)
    assert all(run(planned, touching))


def test_reset_forgets_the_airborne_history():
    gate = TouchdownGate(MIN_AIR)
    for _ in range(MIN_AIR):
        gate.update(np.ones(4, dtype=bool), np.zeros(4))
    assert not gate.update(np.ones(4, dtype=bool), np.zeros(4)).any()
    gate.reset()
    assert gate.update(np.ones(4, dtype=bool), np.zeros(4)).all()


def test_rejects_a_zero_air_time():
    with pytest.raises(ValueError, match="min_air_ticks"):
        TouchdownGate(0)
