"""The trot contact schedule: durations, alternation, phase continuity when the gait changes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vaeloco.services.planner.gait_schedule import (
    PAIR_A,
    PAIR_B,
    STANCE_AB,
    STANCE_BA,
    SWING_A,
    SWING_B,
    Phase,
    TrotSchedule,
)
from vaeloco.shared.clock import TICK_S
from vaeloco.shared.messages import GaitParams

DT = TICK_S


def contact_sequence(schedule: TrotSchedule, gait: GaitParams, seconds: float) -> np.ndarray:
    rows = []
    for _ in range(round(seconds / DT)):
        rows.append(schedule.phase.contact.copy())
        schedule.advance(DT, gait)
    return np.array(rows)


def run_lengths(flags: np.ndarray) -> list[int]:
    """Lengths of the complete True runs (not touching either end)."""
    padded = np.concatenate([[False], flags, [False]]).astype(int)
    edges = np.flatnonzero(np.diff(padded))
    return [b - a for a, b in zip(edges[0::2], edges[1::2], strict=True)
            if a > 0 and b < len(flags)]


@pytest.mark.parametrize(("swing_s", "stance_s"), [(0.5, 0.075), (0.3, 0.05), (0.2, 0.0)])
def test_trot_alternates_diagonal_pairs_with_the_commanded_durations(swing_s, stance_s):
    schedule = TrotSchedule(start_stance_s=0.3)
    contact = contact_sequence(schedule, GaitParams(swing_s=swing_s, stance_s=stance_s), 4.0)
    # Diagonal legs always move together, the two pairs never swing at the same time.
    assert np.array_equal(contact[:, PAIR_A[0]], contact[:, PAIR_A[1]])
    assert np.array_equal(contact[:, PAIR_B[0]], contact[:, PAIR_B[1]])
    assert not ((contact[:, PAIR_A[0]] == 0) & (contact[:, PAIR_B[0]] == 0)).any()
    for leg in range(4):
        swings = run_lengths(contact[:, leg] == 0)
        assert len(swings) >= 3
        assert all(abs(n * DT - swing_s) <= DT + 1e-9 for n in swings)
    stances = run_lengths(contact.all(axis=1))
    if stance_s > 0:
        assert all(abs(n * DT - stance_s) <= DT + 1e-9 for n in stances)
    else:
        assert stances == []
    # It starts in full stance for start_stance_s, then pair A swings first.
    first_swing = int(np.argmax(contact[:, PAIR_A[0]] == 0))
    assert abs(first_swing * DT - 0.3) <= DT
    assert contact[first_swing, PAIR_B[0]] == 1


def test_changing_the_swing_duration_mid_swing_keeps_the_phase():
    schedule = TrotSchedule(start_stance_s=0.0)
    slow, fast = GaitParams(swing_s=0.5, stance_s=0.075), GaitParams(swing_s=0.25, stance_s=0.05)
    schedule.phase = Phase(SWING_A, 0.0)
    for _ in range(80):  # 0.2 s of a 0.5 s swing: 40 % done
        schedule.advance(DT, slow)
    before = schedule.phase
    assert before.segment == SWING_A and before.fraction == pytest.approx(0.4)
    after = schedule.advance(DT, fast)
    # No jump: one tick later the fraction moved by dt / new duration only.
    assert after.segment == SWING_A
    assert after.fraction - before.fraction == pytest.approx(DT / 0.25)
    # The rest of the swing (60 %) takes 60 % of the new duration.
    ticks = 1
    while schedule.phase.segment == SWING_A:
        schedule.advance(DT, fast)
        ticks += 1
    assert ticks * DT == pytest.approx(0.6 * 0.25, abs=DT)
    assert schedule.phase.segment == STANCE_AB
    # And the full stance then lasts the new stance duration.
    ticks = 0
    while schedule.phase.segment == STANCE_AB:
        schedule.advance(DT, fast)
        ticks += 1
    assert ticks * DT == pytest.approx(0.05, abs=DT)
    assert schedule.phase.segment == SWING_B


def test_stance_change_mid_stance_and_zero_stance_is_skipped():
    schedule = TrotSchedule(start_stance_s=0.0)
    schedule.phase = Phase(STANCE_AB, 0.5)
    after = schedule.advance(DT, GaitParams(swing_s=0.4, stance_s=0.2))
    assert after.segment == STANCE_AB and after.fraction == pytest.approx(0.5 + DT / 0.2)
    # Dropping the stance to zero ends it at once; the next swing starts.
    after = schedule.advance(DT, GaitParams(swing_s=0.4, stance_s=0.0))
    assert after.segment == SWING_B
    assert after.fraction == pytest.approx(DT / 0.4)


@settings(max_examples=50, deadline=None)
@given(swing=st.floats(0.1, 0.6), stance=st.floats(0.0, 0.4), fraction=st.floats(0.0, 0.999),
       segment=st.sampled_from([SWING_A, STANCE_AB, SWING_B, STANCE_BA]),
       steps=st.integers(1, 7))
def test_advancing_in_pieces_equals_advancing_at_once(swing, stance, fraction, segment, steps):
    gait = GaitParams(swing_s=swing, stance_s=stance)
    schedule = TrotSchedule(start_stance_s=0.0)
    start = Phase(segment, fraction)
    whole = schedule.advanced(start, steps * DT, gait)
    pieces = start
    for _ in range(steps):
        pieces = schedule.advanced(pieces, DT, gait)
    assert pieces.segment == whole.segment
    assert pieces.fraction == pytest.approx(whole.fraction, abs=1e-9)


def test_timeline_and_preview_agree_with_advancing():
    gait = GaitParams(swing_s=0.5, stance_s=0.075)
    schedule = TrotSchedule(start_stance_s=0.0)
    schedule.phase = Phase(SWING_B, 0.25)
    timeline = schedule.timeline(gait, 4)
    assert [seg.segment for seg in timeline] == [SWING_B, STANCE_BA, SWING_A, STANCE_AB, SWING_B]
    assert timeline[0].duration_s == pytest.approx(0.375)
    assert timeline[1].start_s == pytest.approx(0.375)
    assert timeline[-1].end_s == pytest.approx(0.375 + 0.075 + 0.5 + 0.075 + 0.5)
    preview = schedule.preview(20, DT, gait)
    assert preview[0] == schedule.phase
    assert preview[19].fraction == pytest.approx(0.25 + 19 * DT / 0.5)
    assert schedule.phase == Phase(SWING_B, 0.25)  # preview does not advance the schedule
