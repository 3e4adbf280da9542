"""Does the robot survive a push? One trial in one process, lockstep, with the whole walking
system as ``vaeloco up`` runs it (sim, VAE planner, WBC, operator, ELBO monitor detecting only:
:func:`vaeloco.loops.walk_loop`).

The robot stands (amplitude 0) or trots in place at the nominal gait (swing 0.25 s, stance
0.075 s, the model's drive amplitude) from the start; at ``push_at_s`` (plus a gait-phase offset)
a constant force acts on the base for the push's duration; it survived if it has not fallen
``observe_s`` after the push ends (fall: base below 0.3 m or a body other than a foot on the
ground). What the sim's push limits allow is measured with these trials
(``python -m bench.push_limits``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from vaeloco.loops import WalkConfig, default_gait, walk_loop
from vaeloco.services.monitor.core import MonitorConfig

ROBOT_STATES = ("stand", "walk")
PHASE_OFFSET_S = 0.1625  # half a pair's period at the nominal gait: the other pair in swing


@dataclass(frozen=True)
class PushTrial:
    force_world: tuple[float, float, float]  # N, world frame
    duration_s: float
    robot_state: str = "walk"  # "stand" | "walk"
    phase: int = 0  # 0: push at push_at_s; 1: half a pair's period later
    robot: str = "anymal_b"
    push_at_s: float = 2.5
    observe_s: float = 3.0
    seed: int = 0


@dataclass
class PushOutcome:
    survived: bool
    fell: str | None
    fell_at_s: float | None
    lowest_base_m: float
    peak_speed_mps: float  # largest horizontal base speed after the push's onset


def run_push_trial(trial: PushTrial) -> PushOutcome:
    """Walk (or stand), push as ``trial`` says (as a fall test: no limit applies), watch."""
    if trial.robot_state not in ROBOT_STATES:
        raise ValueError(f"robot_state must be one of {ROBOT_STATES}")
    stand = dataclasses.replace(default_gait("vae"), amplitude=0.0)
    loop = walk_loop(WalkConfig(robot=trial.robot, planner="vae", seed=trial.seed,
                                monitor=MonitorConfig(respond=False),  # as vaeloco up
                                gait=None if trial.robot_state == "walk" else stand))
    push_at_s = trial.push_at_s + trial.phase * PHASE_OFFSET_S
    end_s = push_at_s + trial.duration_s + trial.observe_s
    lowest, peak = float(loop.state.base_pos_world[2]), 0.0
    pushed = False
    while loop.t_s < end_s:
        if not pushed and loop.t_s >= push_at_s:
            loop.push(np.asarray(trial.force_world, dtype=float), trial.duration_s,
                      fall_test=True)
            pushed = True
        tick = loop.step()
        state = tick.next_state
        lowest = min(lowest, float(state.base_pos_world[2]))
        if pushed:
            peak = max(peak, float(np.hypot(*state.base_twist_base[:2])))
        if tick.fell is not None:
            return PushOutcome(False, tick.fell, loop.t_s, lowest, peak)
    return PushOutcome(True, None, None, lowest, peak)
