"""Touchdown gating: which feet the QP treats as stance, from the plan and the measured contact.

A plan's contact schedule is a prediction (a learned planner's an uncertain one), and the feet
do not always land when it says:

- early touchdown: a foot in planned swing that reaches the ground would be pushed on into it by
  the swing task, with no contact force to balance it. Once it has been off the ground for at
  least ``min_air_ticks`` (so the contact at lift-off does not count), a foot in planned swing
  that measures contact is stance until its plan has it in stance too.
- late touchdown: a foot in planned stance that is still in the air would be given a ground
  force it cannot get; the QP's torques then drive it down unopposed and it slams into the
  ground. A foot in planned stance that has been off the ground for ``min_air_ticks`` or more
  is swing (it tracks the plan's foot reference) until it measures contact.
"""

from __future__ import annotations

import numpy as np

NUM_LEGS = 4


class TouchdownGate:
    """Per-leg state of the early-touchdown rule; one ``update`` per control tick."""

    def __init__(self, min_air_ticks: int) -> None:
        if min_air_ticks < 1:
            raise ValueError(f"min_air_ticks must be >= 1, got {min_air_ticks}")
        self.min_air_ticks = min_air_ticks
        self._air_ticks = np.zeros(NUM_LEGS, dtype=int)  # consecutive ticks without contact
        self._lifted = np.zeros(NUM_LEGS, dtype=bool)  # airborne during this planned swing
        self._landed = np.zeros(NUM_LEGS, dtype=bool)  # touched down during this planned swing

    def reset(self) -> None:
        self._air_ticks[:] = 0
        self._lifted[:] = False
        self._landed[:] = False

    @property
    def landed_early(self) -> np.ndarray:
        """(4,) bool: feet in planned swing that the gate holds as stance."""
        return self._landed.copy()

    def update(self, planned_stance: np.ndarray, measured_contact: np.ndarray) -> np.ndarray:
        """(4,) bool stance for this tick from the planned stance and the measured contact."""
        planned = np.asarray(planned_stance, dtype=bool)
        touching = np.asarray(measured_contact) > 0.5
        self._air_ticks = np.where(touching, 0, self._air_ticks + 1)
        airborne = self._air_ticks >= self.min_air_ticks
        self._lifted = ~planned & (self._lifted | airborne)
        self._landed = ~planned & (self._landed | (self._lifted & touching))
        return (planned & ~airborne) | self._landed
