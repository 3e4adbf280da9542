"""The monitor's queue of states to judge: a monitor that falls a whole queue behind starts over
from the newest state (one gap in the stream it judges, so one re-arm), and a sim reset queued
among the states it drops still reaches the core."""

from __future__ import annotations

import queue

import pytest

from vaeloco.services.monitor.node import _RESET, StateQueue


def drain(states: StateQueue) -> list[object]:
    out = []
    while True:
        try:
            out.append(states.get(timeout_s=0.0))
        except queue.Empty:
            return out


def test_states_come_out_in_order_while_there_is_room() -> None:
    states = StateQueue(capacity=4)
    assert [states.put(k) for k in range(4)] == [0, 0, 0, 0]
    assert drain(states) == [0, 1, 2, 3]


def test_a_full_queue_starts_over_from_the_new_state() -> None:
    states = StateQueue(capacity=4)
    for k in range(4):
        states.put(k)
    assert states.put(4) == 4  # all four dropped at once: one gap (0..3), not one per state
    assert [states.put(k) for k in (5, 6)] == [0, 0]
    assert drain(states) == [4, 5, 6]  # contiguous from the restart


@pytest.mark.parametrize("new", [4, _RESET])
def test_a_reset_among_the_dropped_is_kept(new: object) -> None:
    states = StateQueue(capacity=4)
    for item in (0, _RESET, 2, 3):
        states.put(item)
    assert states.put(new) == 3
    assert drain(states) == ([_RESET, 4] if new == 4 else [_RESET])
