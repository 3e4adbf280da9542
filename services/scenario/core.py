"""Timed gait requests and pushes, keyed by robot time: the pure core of the scenario service.

A scenario is a list of steps (robot time [s], and a partial GaitParams or a push).
:class:`ScenarioCore` is fed the robot time of each state and returns the steps whose time has
come, each once and in order; the node sends a request to the operator as ``operator/gait/set``,
so the operator's rate limits and validation apply to it as to any user's, and a push to the sim
as ``sim/push``, which the sim checks against its push limits as any user's.

``square`` (the default of ``vaeloco up``): stand up into the trot, then four sides of a square,
each a straight walk at 0.3 m/s and a 90 degree turn on the spot at 0.4 rad/s, with the gait
changing along the way (cadence from the paper's slowest 312.5 ms to 150 ms, full-support
time down to 0, step height), then the robot comes to stand (amplitude 0).

``push``: a trot at 250 ms swing and 0.2 m/s, a 250 N sideways push for 0.1 s (inside the push
limits; the monitor sees it, and with ``--monitor-respond`` quickens the cadence), then stand.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np

from vaeloco.shared.messages import GaitParams, Push, decode, decode_patch, encode

WALK_VX_MPS = 0.3
TURN_WZ_RADPS = 0.4
SIDE_S = 6.0  # straight walk per side
TURN_S = (math.pi / 2) / TURN_WZ_RADPS  # 90 degrees


@dataclass(frozen=True)
class ScenarioStep:
    t_s: float  # robot time at which it is sent
    request: dict[str, float] | None = None  # partial GaitParams, to the operator
    push: dict[str, object] | None = None  # Push fields (force_world [N], duration_s), to the sim

    def push_message(self) -> Push:
        if self.push is None:
            raise ValueError(f"the step at {self.t_s} s is a gait request, not a push")
        fields = dict(self.push)
        fields["force_world"] = np.asarray(fields["force_world"], dtype=float)
        return decode(encode(Push(**fields)), Push)  # the codec's own validation


def square(amplitude: float) -> list[ScenarioStep]:
    """The demo: a square walk with gait changes; ``amplitude`` is the model's drive amplitude."""
    # Per side: the swing and full-support time of its straight walk, and the step height as a
    # fraction of the drive amplitude (paper §V-E, V-G: cadence, stance and swing height set
    # online while walking).
    sides = [(0.3125, 0.075, 1.0), (0.25, 0.075, 1.0), (0.15, 0.0, 1.0), (0.25, 0.075, 0.8)]
    steps = [ScenarioStep(1.0, {"swing_s": 0.5, "stance_s": 0.075, "amplitude": amplitude})]
    t = 3.0
    for swing_s, stance_s, height in sides:
        steps.append(ScenarioStep(t, {"swing_s": swing_s, "stance_s": stance_s,
                                      "amplitude": height * amplitude, "vx": WALK_VX_MPS,
                                      "wz": 0.0}))
        t += SIDE_S
        steps.append(ScenarioStep(t, {"vx": 0.0, "wz": TURN_WZ_RADPS}))
        t += TURN_S
    steps.append(ScenarioStep(t, {"vx": 0.0, "wz": 0.0}))
    steps.append(ScenarioStep(t + 2.0, {"amplitude": 0.0}))
    return steps


PUSH_FORCE_N = 250.0  # sideways, for 0.1 s (paper Fig. 11's case; inside the push limits)


def push(amplitude: float) -> list[ScenarioStep]:
    """A trot, one sideways push, stand: what the monitor detects and responds to."""
    return [ScenarioStep(1.0, {"swing_s": 0.5, "stance_s": 0.075, "amplitude": amplitude}),
            ScenarioStep(3.0, {"swing_s": 0.25, "vx": 0.2}),
            ScenarioStep(6.0, push={"force_world": [0.0, PUSH_FORCE_N, 0.0],
                                    "duration_s": 0.1}),
            ScenarioStep(9.0, {"vx": 0.0}),
            ScenarioStep(11.0, {"amplitude": 0.0})]


SCENARIOS = ("square", "push", "none")


def scenario_steps(name: str, amplitude: float) -> list[ScenarioStep]:
    if name == "square":
        return square(amplitude)
    if name == "push":
        return push(amplitude)
    if name == "none":
        return []
    raise ValueError(f"unknown scenario {name!r}, valid: {', '.join(SCENARIOS)}")


def duration_s(steps: list[ScenarioStep], settle_s: float = 3.0) -> float:
    """How long the scenario runs: its last step plus ``settle_s``."""
    return (steps[-1].t_s if steps else 0.0) + settle_s


class ScenarioCore:
    """Releases each step once the robot time reaches it."""

    def __init__(self, steps: list[ScenarioStep]) -> None:
        times = [s.t_s for s in steps]
        if times != sorted(times):
            raise ValueError("scenario steps must be in time order")
        for step in steps:  # the operator's and the codec's own validation
            if (step.request is None) == (step.push is None):
                raise ValueError(f"a scenario step is a request or a push: {step}")
            if step.request is not None:
                decode_patch(json.dumps(step.request).encode(), GaitParams)
            else:
                step.push_message()
        self.steps = list(steps)
        self._next = 0

    @property
    def done(self) -> bool:
        return self._next >= len(self.steps)

    def due(self, t_s: float) -> list[ScenarioStep]:
        """The steps whose time is <= ``t_s`` and that were not returned before."""
        out = []
        while self._next < len(self.steps) and self.steps[self._next].t_s <= t_s:
            out.append(self.steps[self._next])
            self._next += 1
        return out
