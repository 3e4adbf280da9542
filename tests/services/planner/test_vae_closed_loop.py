"""The VAE planner in closed loop with the WBC and the MuJoCo sim, one process, lockstep.

The shipped default checkpoint plans every tick from the encoded 400 Hz state stream and the
drive signal; gait requests go through the operator core (rate limits) as over Zenoh. Every
number is measured from the sim's RobotState stream (contact flags from the foot forces, the
base twist and height), never from the planner.

One continuous run (``walk``): the robot stands up into the trot at the dataset's cadence (swing
0.5 s), goes to the paper's operating cadence (swing 0.25 s) and walks forward at 0.3 m/s, turns
on the spot at 0.4 rad/s, then sweeps the swing 312.5 -> 125 ms (§V-E), takes the stance to the
operator's minimum (0 s), comes to stand at amplitude 0 and trots again.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from vaeloco import gait_metrics
from vaeloco.closed_loop import ClosedLoop
from vaeloco.loops import vae_loop
from vaeloco.shared.clock import TICK_S
from vaeloco.shared.episodes import Episode, EpisodeRecorder

DT_S = TICK_S
# (robot time [s], request): the scenario of the run
DATA_S = 0.0, 6.0  # swing 0.5 s, stance 0.075 s: the dataset's trot
WALK_S = 6.0, 16.0  # swing 0.25 s, vx = 0.3 m/s
TURN_S = 16.0, 26.0  # wz = 0.4 rad/s
SLOW_S = 26.0, 31.0  # swing 0.3125 s (the paper's slowest)
FAST_S = 31.0, 36.0  # swing 0.125 s (the paper's fastest)
NO_STANCE_S = 36.0, 41.0  # stance 0 s
STAND_S = 41.0, 46.0  # amplitude 0
AGAIN_S = 46.0, 50.0  # swing 0.25 s, stance 0.075 s, the dataset's amplitude
END_S = AGAIN_S[1]
SETTLE_S = 2.0  # after each change, before measuring
# commanded swing [s] -> the spans walked with it
SWING_SPANS = {0.5: (DATA_S,), 0.25: (WALK_S, TURN_S), 0.3125: (SLOW_S,), 0.125: (FAST_S,)}
MID_SWING_FROM_S, MID_SWING_TO_S = 0.25, 0.125  # the paper: 4 -> 8 steps/s in one footstep (§V-E)


@dataclass
class Run:
    episode: Episode
    fell: str | None
    amplitude: float

    def window(self, span: tuple[float, float]) -> np.ndarray:
        t = self.episode["t"]
        return (t >= span[0] + SETTLE_S) & (t < span[1])


@pytest.fixture(scope="module")
def walk() -> Run:
    loop = vae_loop("anymal_b")
    amplitude = loop.planner.latent.drive_amplitude
    requests = {
        DATA_S[0]: dict(swing_s=0.5, stance_s=0.075, amplitude=amplitude),
        WALK_S[0]: dict(swing_s=0.25, vx=0.3),
        TURN_S[0]: dict(vx=0.0, wz=0.4),
        SLOW_S[0]: dict(wz=0.0, swing_s=0.3125),
        FAST_S[0]: dict(swing_s=0.125),
        NO_STANCE_S[0]: dict(stance_s=0.0),
        STAND_S[0]: dict(amplitude=0.0),
        AGAIN_S[0]: dict(swing_s=0.25, stance_s=0.075, amplitude=amplitude),
    }
    ticks = {round(t / DT_S): request for t, request in requests.items()}
    recorder = EpisodeRecorder()
    fell = None
    for k in range(round(END_S / DT_S)):
        if k in ticks:
            loop.request(**ticks[k])
        state = loop.step().state
        gait = loop.operator.gait
        recorder.add(state, command_twist=np.array([gait.vx, gait.vy, gait.wz]),
                     swing_cmd_s=np.array(gait.swing_s))
        fell = loop.fall_reason()
        if fell is not None:
            break
    return Run(recorder.episode(), fell, amplitude)


def test_walks_the_whole_scenario_without_falling(walk: Run) -> None:
    assert walk.fell is None, f"{walk.fell} at t = {walk.episode['t'][-1]:.2f} s"
    assert walk.episode.ticks == round(END_S / DT_S)
    assert walk.episode["base_pos_world"][:, 2].min() > 0.4


def test_follows_the_twist_command(walk: Run) -> None:
    ep = walk.episode
    twist = ep["base_twist_base"]
    forward = walk.window(WALK_S)
    turn = walk.window(TURN_S)
    vx, vy = twist[forward, 0].mean(), twist[forward, 1].mean()
    wz = twist[turn, 5].mean()
    travel_m = np.linalg.norm(ep["base_pos_world"][forward][-1, :2]
                              - ep["base_pos_world"][forward][0, :2])
    print(f"forward: vx {vx:.3f} vy {vy:.3f} m/s (command 0.3, 0), {travel_m:.2f} m; "
          f"turn: wz {wz:.3f} rad/s (command 0.4), vx {twist[turn, 0].mean():.3f}")
    assert np.hypot(vx - 0.3, vy) < 0.1
    assert abs(wz - 0.4) < 0.15
    assert abs(twist[turn, 0].mean()) < 0.1


def test_trots_diagonal_pairs(walk: Run) -> None:
    """LF moves with RH and RF with LH: each diagonal pair's feet are in the same contact
    state most of the time, and the two pairs are never both in swing."""
    contact = walk.episode["contact"][walk.window(WALK_S)] > 0.5
    same_a = (contact[:, 0] == contact[:, 3]).mean()
    same_b = (contact[:, 1] == contact[:, 2]).mean()
    both_pairs_up = (~contact[:, 0] & ~contact[:, 3] & ~contact[:, 1] & ~contact[:, 2]).mean()
    print(f"pair A agreement {same_a:.3f}, pair B {same_b:.3f}, flight {both_pairs_up:.3f}")
    assert same_a > 0.85 and same_b > 0.85
    assert both_pairs_up < 0.02


def swing_medians_s(walk: Run) -> dict[float, float]:
    """Median measured swing per commanded value (SWING_SPANS), and the range reached."""
    contact = walk.episode["contact"]
    medians = {}
    for swing_s, spans in SWING_SPANS.items():
        swings = np.concatenate([gait_metrics.swing_durations_s(
            contact[walk.window(span)], DT_S) for span in spans])
        assert swings.size >= 8, (swing_s, swings)
        medians[swing_s] = float(np.median(swings))
        print(f"commanded {swing_s} s: measured median {medians[swing_s]:.3f} s "
              f"({medians[swing_s] / swing_s - 1:+.1%}), p10-p90 "
              f"{np.percentile(swings, 10):.3f}-{np.percentile(swings, 90):.3f} s "
              f"(n {swings.size})")
    return medians


def test_a_faster_cadence_gives_shorter_swings(walk: Run) -> None:
    medians = swing_medians_s(walk)
    assert medians[0.125] < medians[0.25] - 0.05 < medians[0.3125] - 0.08
    assert medians[0.25] < medians[0.5] - 0.15


def test_swing_durations_within_15_percent_of_the_command(walk: Run) -> None:
    for swing_s, median_s in swing_medians_s(walk).items():
        assert median_s == pytest.approx(swing_s, rel=0.15)


def test_stance_goes_down_to_its_minimum(walk: Run) -> None:
    """Full support at the fastest cadence with stance 0.075 s, then with stance 0: shorter,
    and reported against the dataset's 0.075 s (paper: 19.4 ms mean at its minimum, §V-E)."""
    contact = walk.episode["contact"]
    with_stance = gait_metrics.full_stance_durations_s(contact[walk.window(FAST_S)], DT_S)
    minimum = gait_metrics.full_stance_durations_s(contact[walk.window(NO_STANCE_S)], DT_S)
    print(f"full support at swing 0.125 s: stance 0.075 -> mean {with_stance.mean():.4f} s, "
          f"stance 0 -> mean {minimum.mean():.4f} s (p10-p90 {np.percentile(minimum, 10):.4f}-"
          f"{np.percentile(minimum, 90):.4f}, n {minimum.size})")
    assert minimum.size >= 8
    assert minimum.mean() < with_stance.mean() - 0.005
    assert minimum.mean() < 0.075


def test_amplitude_zero_comes_to_stand_and_walks_again(walk: Run) -> None:
    ep = walk.episode
    stand = walk.window(STAND_S)
    all_down = (ep["contact"][stand] > 0.5).all(axis=1).mean()
    print(f"amplitude 0: all four feet down {all_down:.3f} of the time, base height "
          f"{ep['base_pos_world'][stand, 2].min():.3f}-{ep['base_pos_world'][stand, 2].max():.3f}")
    assert all_down > 0.95
    assert np.ptp(ep["base_pos_world"][stand, 2]) < 0.03
    assert gait_metrics.swing_durations_s(ep["contact"][walk.window(AGAIN_S)], DT_S).size >= 8


def _walk_until(loop: ClosedLoop, seconds: float, recorder: EpisodeRecorder) -> None:
    while loop.state.t < seconds - 1e-9:
        state = loop.step().state
        recorder.add(state)
        assert loop.fall_reason() is None, loop.fall_reason()


def test_a_shorter_swing_commanded_mid_swing_shortens_that_swing() -> None:
    """The paper's within-one-footstep cadence change (§V-E, 4 -> 8 steps per second): two runs,
    identical up to the middle of an LF swing at 0.25 s; in one the swing is commanded to
    0.125 s there. The swing in progress ends earlier than in the unchanged run."""
    def trotting_loop() -> ClosedLoop:
        loop = vae_loop("anymal_b")
        loop.request(swing_s=MID_SWING_FROM_S, stance_s=0.075,
                     amplitude=loop.planner.latent.drive_amplitude)
        return loop

    baseline_loop = trotting_loop()
    baseline = EpisodeRecorder()
    _walk_until(baseline_loop, 6.0, baseline)
    ep = baseline.episode()
    swings = [(a, b) for leg, a, b in gait_metrics.swing_runs(ep["contact"])
              if leg == 0 and ep["t"][a] > 4.0 and (b - a) * DT_S > 0.15]
    start, end = swings[0]
    change_t = ep["t"][start] + 0.1  # well inside the swing (~0.25 s long)

    changed_loop = trotting_loop()
    changed = EpisodeRecorder()
    _walk_until(changed_loop, change_t, changed)
    changed_loop.request(swing_s=MID_SWING_TO_S)
    _walk_until(changed_loop, ep["t"][end] + 0.2, changed)
    contact = changed.episode()["contact"]
    np.testing.assert_array_equal(contact[:start + 1], ep["contact"][:start + 1])  # same so far
    landed = start + np.flatnonzero(contact[start:, 0] > 0.5)[0]
    baseline_s, changed_s = (end - start) * DT_S, (landed - start) * DT_S
    print(f"LF swing from t = {ep['t'][start]:.3f} s, change at +0.1 s: {baseline_s:.4f} s "
          f"unchanged, {changed_s:.4f} s with swing_s {MID_SWING_FROM_S} -> {MID_SWING_TO_S}")
    assert changed_s < baseline_s - 0.015
