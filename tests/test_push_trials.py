"""The largest pushes the sim accepts without a fall test do not drop the robot (lockstep, the
whole walking system of ``vaeloco up``), standing and walking, in every direction."""

import multiprocessing as mp

import pytest

from vaeloco.push_trials import PushTrial, run_push_trial
from vaeloco.services.sim.push_limits import push_limits
from vaeloco.shared.messages import MAX_PUSH_DURATION_S, Push

OBSERVE_S = 2.0  # after the push's start: a robot that a push drops is down within ≈ 1 s


def largest_accepted(robot: str) -> list[PushTrial]:
    """At the corner of the force and impulse limits, and the longest push at the impulse
    limit, in +-x and +-y; the largest push down and up for the longest duration."""
    limits = push_limits(robot)
    corner_s = limits.horizontal_impulse_max_ns / limits.horizontal_force_max_n
    trials = []
    for state in ("stand", "walk"):
        for direction in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            for duration_s in (corner_s, MAX_PUSH_DURATION_S):
                force = limits.horizontal_force_limit_n(duration_s)
                trials.append(PushTrial((force * direction[0], force * direction[1], 0.0),
                                        duration_s, state, robot=robot, observe_s=OBSERVE_S))
        trials.append(PushTrial((0.0, 0.0, -limits.down_force_max_n), MAX_PUSH_DURATION_S,
                                state, robot=robot, observe_s=OBSERVE_S))
        trials.append(PushTrial((0.0, 0.0, limits.up_force_max_n), MAX_PUSH_DURATION_S, state,
                                robot=robot, observe_s=OBSERVE_S))
    return trials


@pytest.mark.timeout(900)
def test_the_largest_accepted_pushes_do_not_drop_the_robot():
    trials = largest_accepted("anymal_b")
    limits = push_limits("anymal_b")
    for trial in trials:  # each is accepted as it is, no fall test
        limits.check(Push(force_world=trial.force_world, duration_s=trial.duration_s))
    with mp.get_context("spawn").Pool(2) as pool:
        outcomes = pool.map(run_push_trial, trials)
    fell = [(t, o) for t, o in zip(trials, outcomes, strict=True) if not o.survived]
    assert not fell, "\n".join(f"{t.robot_state} {t.force_world} N for {t.duration_s:.2f} s: "
                               f"{o.fell} at {o.fell_at_s:.2f} s" for t, o in fell)
    assert min(o.lowest_base_m for o in outcomes) > 0.35
