"""Operator core: the one writer of the effective gait parameters. No I/O.

Requests (partial GaitParams) set a *target*; each tick the *effective* parameters move towards it
no faster than :class:`RateLimits` allow, so no step in a request reaches the robot as a step. A
monitor override patches the swing duration for a while and then expires by itself. A bad request
is rejected whole and changes nothing.

Standing means standing: amplitude 0 is the stand command, and a twist needs steps. A request that
leaves the target amplitude at 0 with a non-zero twist is rejected (set an amplitude to walk), and
a request of amplitude 0 also brings the twist targets to 0 (the base is never dragged over the
ground by a twist on a standing robot).

The gait envelope (:mod:`.envelope`) bounds every target: a request whose target lies outside the
range the planner was measured to walk is refused whole, naming each parameter outside.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from vaeloco.services.operator.envelope import GaitEnvelope
from vaeloco.shared.messages import GaitOverride, GaitParams, MessageError, decode_patch


@dataclass(frozen=True)
class RateLimits:
    """Largest change per second of each effective parameter (ours)."""

    swing_s: float = 2.0  # s/s: 312.5 → 125 ms in ~0.1 s, within one footstep (paper §V-E)
    stance_s: float = 1.0  # s/s
    amplitude: float = 5.0  # 1/s
    vx: float = 0.5  # m/s²
    vy: float = 0.5  # m/s²
    wz: float = 1.0  # rad/s²


TWIST_FIELDS = ("vx", "vy", "wz")


def _approach(current: float, target: float, max_step: float) -> float:
    return current + max(-max_step, min(max_step, target - current))


class OperatorCore:
    """Target and effective gait, rate limits, the gait envelope and the monitor's temporary
    override. ``envelope`` None: the message contract's ranges (nothing measured)."""

    def __init__(self, initial: GaitParams | None = None, limits: RateLimits | None = None,
                 envelope: GaitEnvelope | None = None) -> None:
        self.target = initial or GaitParams()
        self.gait = self.target  # effective
        self.limits = limits or RateLimits()
        self.envelope = envelope or GaitEnvelope.contract()
        self._override: GaitOverride | None = None
        self._override_until_s = 0.0

    def apply_request(self, payload: bytes) -> GaitParams:
        """Set a new target from a partial update (JSON or msgpack); raises MessageError and
        changes nothing if any field is bad. Returns the new target."""
        fields = decode_patch(payload, GaitParams)
        target = dataclasses.replace(self.target, **fields)
        if target.amplitude == 0.0 and "amplitude" in fields:
            target = dataclasses.replace(target, vx=0.0, vy=0.0, wz=0.0)
        elif target.amplitude == 0.0 and any(getattr(target, n) != 0.0 for n in TWIST_FIELDS):
            raise MessageError("a twist needs steps: the target amplitude is 0 (stand); set "
                               "'amplitude' > 0 in the same or an earlier request to walk")
        self.envelope.check(target)
        self.target = target
        return self.target

    def apply_override(self, override: GaitOverride, now_s: float) -> None:
        self._override = override
        self._override_until_s = now_s + override.expiry_s

    def override_active(self, now_s: float) -> bool:
        return self._override is not None and now_s < self._override_until_s

    def tick(self, now_s: float, dt_s: float) -> bool:
        """Advance the effective gait by ``dt_s``; True if it changed."""
        goal = self.target
        if self.override_active(now_s):
            goal = dataclasses.replace(goal, swing_s=self._override.swing_s)
        elif self._override is not None:
            self._override = None  # expired
        changes = {name: _approach(getattr(self.gait, name), getattr(goal, name),
                                   getattr(self.limits, name) * dt_s)
                   for name in GaitParams.field_specs()}
        new = GaitParams(**changes)
        changed = any(getattr(new, n) != getattr(self.gait, n) for n in changes)
        self.gait = new
        return changed
