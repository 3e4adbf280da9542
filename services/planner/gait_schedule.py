"""Trot contact schedule (paper §IV-A): the diagonal pairs LF+RH and RF+LH swing in turn, with a
full-stance phase between swings.

One gait cycle is four segments: swing of pair A (LF, RH), full stance, swing of pair B (RF, LH),
full stance; segment durations are ``GaitParams.swing_s`` and ``GaitParams.stance_s``. The phase
is (segment, fraction of it done). Each tick it advances by dt / duration of the segment it is in,
so a change of the durations mid-segment keeps the phase continuous: the remaining part of the
segment is simply run at the new rate. A segment of zero duration (``stance_s = 0``) is skipped.
The schedule starts in a full stance of ``start_stance_s`` before the first swing, so the base can
shift its weight before the first lift-off.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vaeloco.shared.messages import GaitParams

SWING_A, STANCE_AB, SWING_B, STANCE_BA = 0, 1, 2, 3
NUM_SEGMENTS = 4
PAIR_A = (0, 3)  # LF, RH (canonical leg indices)
PAIR_B = (1, 2)  # RF, LH
SEGMENT_CONTACT = np.array([[0, 1, 1, 0], [1, 1, 1, 1], [1, 0, 0, 1], [1, 1, 1, 1]], dtype=float)
MIN_DURATION_S = 1e-9  # shorter segments are skipped


def is_swing(segment: int) -> bool:
    return segment in (SWING_A, SWING_B)


def swing_pair(segment: int) -> tuple[int, int]:
    """The legs swinging in a swing segment."""
    return PAIR_A if segment == SWING_A else PAIR_B


@dataclass(frozen=True)
class Phase:
    """Where the gait is: a segment (0..3), the fraction of it done [0, 1), and whether this is
    the initial full stance (which lasts ``start_stance_s``)."""

    segment: int
    fraction: float
    starting: bool = False

    @property
    def contact(self) -> np.ndarray:
        """(4,) planned stance (1) or swing (0) of each leg."""
        return SEGMENT_CONTACT[self.segment]


@dataclass(frozen=True)
class Segment:
    """One segment of the coming timeline, times relative to now [s]."""

    segment: int
    start_s: float
    duration_s: float
    fraction_at_start: float  # > 0 only for the segment we are in

    @property
    def contact(self) -> np.ndarray:
        return SEGMENT_CONTACT[self.segment]

    @property
    def end_s(self) -> float:
        return self.start_s + self.duration_s


def segment_duration_s(segment: int, gait: GaitParams, starting: bool = False,
                       start_stance_s: float = 0.0) -> float:
    """Duration of a segment under ``gait`` (the initial stance lasts at least start_stance_s)."""
    if is_swing(segment):
        return gait.swing_s
    if starting:
        return max(start_stance_s, gait.stance_s)
    return gait.stance_s


class TrotSchedule:
    """The phase of the trot; :meth:`advance` once per tick, :meth:`preview` for the horizon."""

    def __init__(self, start_stance_s: float = 0.3) -> None:
        self.start_stance_s = start_stance_s
        self.phase = Phase(STANCE_BA, 0.0, starting=True)

    def duration_s(self, phase: Phase, gait: GaitParams) -> float:
        return segment_duration_s(phase.segment, gait, phase.starting, self.start_stance_s)

    def advanced(self, phase: Phase, dt_s: float, gait: GaitParams) -> Phase:
        """The phase ``dt_s`` later under ``gait`` (pure)."""
        segment, fraction, starting = phase.segment, phase.fraction, phase.starting
        remaining_s = dt_s
        for _ in range(64):  # at most a few segments per tick; bounded for safety
            duration = segment_duration_s(segment, gait, starting, self.start_stance_s)
            if duration >= MIN_DURATION_S:
                step = remaining_s / duration
                if fraction + step < 1.0 - 1e-12:
                    return Phase(segment, fraction + step, starting)
                remaining_s = max(remaining_s - (1.0 - fraction) * duration, 0.0)
            segment, fraction, starting = (segment + 1) % NUM_SEGMENTS, 0.0, False
        raise RuntimeError("trot schedule did not advance: every segment has zero duration")

    def advance(self, dt_s: float, gait: GaitParams) -> Phase:
        """Move the phase on by ``dt_s`` under ``gait``; returns the new phase."""
        self.phase = self.advanced(self.phase, dt_s, gait)
        return self.phase

    def preview(self, ticks: int, dt_s: float, gait: GaitParams) -> list[Phase]:
        """Phases of the current tick and the next ``ticks - 1`` ticks (gait held constant)."""
        phases = [self.phase]
        for _ in range(ticks - 1):
            phases.append(self.advanced(phases[-1], dt_s, gait))
        return phases

    def timeline(self, gait: GaitParams, segments: int) -> list[Segment]:
        """The rest of the current segment and the next ``segments`` non-empty ones (gait held)."""
        phase = self.phase
        duration = self.duration_s(phase, gait)
        out = [Segment(phase.segment, 0.0, (1.0 - phase.fraction) * duration, phase.fraction)]
        segment = phase.segment
        while len(out) < segments + 1:
            segment = (segment + 1) % NUM_SEGMENTS
            duration = segment_duration_s(segment, gait)
            if duration >= MIN_DURATION_S:
                out.append(Segment(segment, out[-1].end_s, duration, 0.0))
        return out
