"""Safety supervision of the WBC: plan freshness and what to do when the QP fails.

Times are robot seconds (``RobotState.t``). After a failed QP the last good solution is reused for
at most ``failure_hold_s``; past that (or with no good solution yet) the WBC latches damping until
``reset``.
"""

from __future__ import annotations

import enum


class WbcStatus(enum.StrEnum):
    OK = "ok"  # tracking a fresh plan
    HOLD = "hold"  # no fresh plan: holding the stance captured when the plan went stale
    REUSE = "reuse"  # QP failed: reusing the last good solution
    DAMPING = "damping"  # latched: kp = 0, kd > 0, tau_ff = 0


def plan_is_fresh(state_t_s: float, plan_received_t_s: float | None, timeout_s: float) -> bool:
    """A plan is fresh if it arrived at most ``timeout_s`` ago (None: it arrived just now)."""
    return plan_received_t_s is None or state_t_s - plan_received_t_s <= timeout_s


class FailureSupervisor:
    """Counts consecutive QP failures in robot time and decides reuse or damping."""

    def __init__(self, failure_hold_s: float) -> None:
        self.failure_hold_s = failure_hold_s
        self.first_failure_t_s: float | None = None
        self.damping_latched = False

    def on_success(self) -> None:
        self.first_failure_t_s = None

    def on_failure(self, t_s: float, have_last_good: bool) -> WbcStatus:
        """Record a failure at ``t_s``; REUSE while within the hold time, else latch DAMPING."""
        if self.first_failure_t_s is None:
            self.first_failure_t_s = t_s
        if have_last_good and t_s - self.first_failure_t_s <= self.failure_hold_s:
            return WbcStatus.REUSE
        self.damping_latched = True
        return WbcStatus.DAMPING

    def reset(self) -> None:
        self.first_failure_t_s = None
        self.damping_latched = False
