"""Touchdown gating: which feet the QP treats as stance, from the plan and the measured contact.

A plan's contact schedule is a prediction (a learned planner's an uncertain one), and the feet
do not always land when it says:

- early touchdown: a foot in planned swing that reaches the ground would be pushed on into it by
  the swing task, with no contact force to balance it. Once it has been off the ground for at
  least ``min_air_ticks`` (so the contact at lift-off does not count), a foot in planned swing
  that measures contact is stance until its plan has it in stance too.
- late touchdown: a foot in planned stance that is still well above the ground would be given
  a ground force it cannot get; the QP's torques then drive it down unopposed and it slams into
  the ground. A foot in planned stance that has been off the ground for ``min_air_ticks`` or
  more and is more than ``late_height_m`` above the feet on the ground is swing until it
  measures contact (the WBC then reaches it down to the ground, ``core``). A foot just above
  the ground at its planned touchdown (tracking lag, a few mm) stays stance, as planned.
"""

from __future__ import annotations

import numpy as np

from vaeloco.shared.robots import NUM_LEGS


class TouchdownGate:
    """Per-leg state of the early-touchdown rule; one ``update`` per control tick."""

    def __init__(self, min_air_ticks: int, late_height_m: float = 0.02) -> None:
        if min_air_ticks < 1:
            raise ValueError(f"min_air_ticks must be >= 1, got {min_air_ticks}")
        self.min_air_ticks = min_air_ticks
        self.late_height_m = late_height_m
        self.late = np.zeros(NUM_LEGS, dtype=bool)  # planned stance, held as swing this tick
        self._air_ticks = np.zeros(NUM_LEGS, dtype=int)  # consecutive ticks without contact
        self._lifted = np.zeros(NUM_LEGS, dtype=bool)  # airborne during this planned swing
        self._landed = np.zeros(NUM_LEGS, dtype=bool)  # touched down during this planned swing

    def reset(self) -> None:
        self._air_ticks[:] = 0
        self._lifted[:] = False
        self._landed[:] = False

    def update(self, planned_stance: np.ndarray, measured_contact: np.ndarray,
               height_m: np.ndarray | None = None) -> np.ndarray:
        """(4,) bool stance for this tick from the planned stance, the measured contact and each
        foot's height above the feet on the ground [m] (None: all high, the late rule applies
        to every airborne foot)."""
        planned = np.asarray(planned_stance, dtype=bool)
        touching = np.asarray(measured_contact) > 0.5
        high = (np.ones(NUM_LEGS, dtype=bool) if height_m is None
                else np.asarray(height_m) > self.late_height_m)
        self._air_ticks = np.where(touching, 0, self._air_ticks + 1)
        airborne = self._air_ticks >= self.min_air_ticks
        self._lifted = ~planned & (self._lifted | airborne)
        self._landed = ~planned & (self._landed | (self._lifted & touching))
        self.late = planned & airborne & high
        return (planned & ~self.late) | self._landed
