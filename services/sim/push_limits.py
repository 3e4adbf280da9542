"""Push limits: the largest pushes the sim accepts on ``sim/push`` without ``fall_test``.

A push inside the limits is one the robot was measured to survive, standing and walking, with
the whole walking system as ``vaeloco up`` runs it (``python -m bench.push_limits``: for each
direction and duration the largest force survived at two gait phases). A push outside them is
refused unless it says ``fall_test: true`` — then it is applied as asked, and the robot may fall.

Horizontal pushes are bounded by their force and their impulse (force × duration): a short kick
may be strong, a long shove must be gentle. Vertical pushes are bounded by their force alone, for
any duration up to the contract's 2 s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vaeloco.shared.messages import MessageError, Push


@dataclass(frozen=True)
class PushLimits:
    horizontal_force_max_n: float  # |F_xy| [N]
    horizontal_impulse_max_ns: float  # |F_xy| × duration [N s]
    down_force_max_n: float  # -F_z [N]
    up_force_max_n: float  # +F_z [N]
    source: str

    def horizontal_force_limit_n(self, duration_s: float) -> float:
        """The largest |F_xy| accepted for a push of ``duration_s`` [N]."""
        return min(self.horizontal_force_max_n, self.horizontal_impulse_max_ns / duration_s)

    def violations(self, push: Push) -> list[str]:
        force = np.asarray(push.force_world, dtype=float)
        horizontal = math.hypot(force[0], force[1])
        found = []
        limit = self.horizontal_force_limit_n(push.duration_s)
        if horizontal > limit:
            found.append(f"horizontal {horizontal:.0f} N for {push.duration_s:g} s above "
                         f"{limit:.0f} N (at most {self.horizontal_force_max_n:g} N and "
                         f"{self.horizontal_impulse_max_ns:g} N s)")
        if -force[2] > self.down_force_max_n:
            found.append(f"downward {-force[2]:.0f} N above {self.down_force_max_n:g} N")
        if force[2] > self.up_force_max_n:
            found.append(f"upward {force[2]:.0f} N above {self.up_force_max_n:g} N")
        return found

    def check(self, push: Push) -> None:
        """Raise :class:`MessageError` for a push outside the limits that is not a fall test."""
        if push.fall_test:
            return
        found = self.violations(push)
        if found:
            raise MessageError("a push larger than this robot was measured to survive ("
                               f"{self.source}): " + "; ".join(found) +
                               "; send it with fall_test true to push anyway (it may fall)")


# Measured by `python -m bench.push_limits --robot R` (BENCHMARKS.md, "Push limits"): the largest
# force survived over both gait phases, standing and walking, rounded down.
PUSH_LIMITS: dict[str, PushLimits] = {
    # Weakest: walking, sideways (281 N for 0.1 s, 31 N for 2 s survived; 62.5 N fell), 2 s up
    # walking (156 N).
    "anymal_b": PushLimits(horizontal_force_max_n=280.0, horizontal_impulse_max_ns=28.0,
                           down_force_max_n=250.0, up_force_max_n=150.0,
                           source="python -m bench.push_limits --robot anymal_b, 2026-12-18"),
    # The B model on C (transfer, §V-J): 469 N kicks survived in every direction (the search's
    # top); weakest a 2 s shove walking (+x, -x, -y: 62.5 N survived, 94 N fell) and 2 s up
    # walking (281 N).
    "anymal_c": PushLimits(horizontal_force_max_n=460.0, horizontal_impulse_max_ns=46.0,
                           down_force_max_n=460.0, up_force_max_n=280.0,
                           source="python -m bench.push_limits --robot anymal_c, 2026-12-18"),
}


def push_limits(robot: str) -> PushLimits:
    """The measured limits of ``robot``; KeyError names the robots that have them."""
    try:
        return PUSH_LIMITS[robot]
    except KeyError:
        raise KeyError(f"no push limits measured for {robot!r} (have: "
                       f"{sorted(PUSH_LIMITS)})") from None
