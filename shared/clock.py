"""The control clock every service and tool runs on (paper §III-B: f_c = 400 Hz).

One control tick is 2.5 ms: the sim steps once, the planner plans once, the WBC solves once.
A plan covers the current tick and the next M = 19 (paper §III, §IV-B: 20 rows).
"""

from __future__ import annotations

CONTROL_RATE_HZ = 400.0  # f_c (§III-B)
TICK_S = 1.0 / CONTROL_RATE_HZ  # one control tick [s]
HORIZON_ROWS = 20  # plan rows: the current tick + M = 19 future ones (§III, §IV-B)
# ours: the sim's robot clock (``sim/clock``) goes out with every 8th state, 50 Hz of robot time:
# the operator's update rate; the scenario's steps land on it (20 ms of robot time apart)
CLOCK_TICKS = 8


def is_clock_tick(k: int) -> bool:
    """State ``k`` goes out with a ``sim/clock``."""
    return k % CLOCK_TICKS == 0


def ticks_in(seconds: float) -> int:
    """The whole number of control ticks nearest to ``seconds``."""
    return round(seconds * CONTROL_RATE_HZ)
