"""The expert in closed loop with the WBC and the MuJoCo sim, one process, lockstep.

Every number is measured from the sim's RobotState stream (contact flags from the foot forces,
foot positions, base twist), never from the planner. The twist is resampled every 5 s uniformly
from COMMAND_RANGES. ANYmal B at the dataset's gait, the fast trot and ANYmal C walk 30 s each
(6 commands): 1.5 min of lockstep in two worker processes (the dataset's generation walks
the expert for an hour on every regeneration, and its card lists any fall).
"""

from __future__ import annotations

import multiprocessing as mp
from dataclasses import dataclass

import numpy as np
import pytest

from vaeloco import gait_metrics
from vaeloco.closed_loop import MIN_BASE_HEIGHT_M
from vaeloco.dataset import sample_command
from vaeloco.loops import expert_loop
from vaeloco.services.planner.expert import ExpertPlannerConfig
from vaeloco.shared.clock import TICK_S
from vaeloco.shared.episodes import Episode, EpisodeRecorder
from vaeloco.shared.geometry import feet_world
from vaeloco.shared.robots import get_robot

DT = TICK_S
# The lockstep walks (30-60 s each on a free core) run in the first test that uses them: room for
# a busy machine above the suite's default 300 s.
pytestmark = pytest.mark.timeout(900)


@dataclass
class Run:
    robot: str
    config: ExpertPlannerConfig
    episode: Episode
    fell: str | None

    @property
    def feet_z(self) -> np.ndarray:
        ep = self.episode
        feet = feet_world(ep["base_pos_world"], ep["base_quat_world"],
                                         ep["foot_pos_base"])
        return feet[:, :, 2]


def run(robot: str, seconds: float, seed: int, swing_s: float = 0.5, stance_s: float = 0.075,
        command: tuple[float, float, float] | None = None,
        pushes: tuple[tuple[float, float], ...] = ()) -> Run:
    """Walk for ``seconds``: a fixed ``command`` or one resampled every 5 s; ``pushes`` are
    (time [s], lateral force [N] along the base's y axis) applied for 0.1 s."""
    config = ExpertPlannerConfig(swing_s=swing_s, stance_s=stance_s)
    loop = expert_loop(robot, seed=seed, planner_config=config)
    rng = np.random.default_rng(seed)
    recorder = EpisodeRecorder()
    twist = np.zeros(3)
    push_ticks = {round(t / DT): force for t, force in pushes}
    fell = None
    for k in range(round(seconds / DT)):
        if k % round(5.0 / DT) == 0:
            twist = np.array(command) if command is not None else sample_command(rng)
        if k in push_ticks:
            w, x, y, z = loop.state.base_quat_world
            yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
            lateral = np.array([-np.sin(yaw), np.cos(yaw), 0.0])
            loop.push(push_ticks[k] * lateral, 0.1)
        state = loop.step(config.gait(*twist)).state
        recorder.add(state, command_twist=twist)
        fell = loop.fall_reason()
        if fell is not None:
            break
    return Run(robot, config, recorder.episode(), fell)


WALK_B_S = 30.0  # six commands; an hour of it is walked in every dataset generation
WALK_B_FAST_S = 30.0
WALK_C_S = 30.0


# The three walks are independent: they run side by side in two worker processes (the suite
# runs on two workers beside them), each exactly as it would alone.
WALKS = {"walk_b": (("anymal_b", WALK_B_S, 7), {}),
         "walk_b_fast": (("anymal_b", WALK_B_FAST_S, 8), {"swing_s": 0.3, "stance_s": 0.05}),
         "walk_c": (("anymal_c", WALK_C_S, 9), {})}


def _walk(name: str) -> Run:
    args, kwargs = WALKS[name]
    return run(*args, **kwargs)


@pytest.fixture(scope="module")
def walks() -> dict[str, Run]:
    with mp.get_context("spawn").Pool(2) as pool:
        return dict(zip(WALKS, pool.map(_walk, WALKS), strict=True))


@pytest.fixture(scope="module")
def walk_b(walks) -> Run:
    return walks["walk_b"]


@pytest.fixture(scope="module")
def walk_b_fast(walks) -> Run:
    return walks["walk_b_fast"]


@pytest.fixture(scope="module")
def walk_c(walks) -> Run:
    return walks["walk_c"]


RUNS = ("walk_b", "walk_b_fast", "walk_c")
REQUESTED_S = {"walk_b": WALK_B_S, "walk_b_fast": WALK_B_FAST_S, "walk_c": WALK_C_S}


@pytest.mark.parametrize("name", RUNS)
def test_walks_without_falling(name, request):
    r: Run = request.getfixturevalue(name)
    # No body but a foot sphere (base, hip, thigh, shank) ever touched the ground (sim contacts).
    assert r.fell is None, r.fell
    assert r.episode["base_pos_world"][:, 2].min() > MIN_BASE_HEIGHT_M
    assert r.episode.ticks == round(REQUESTED_S[name] / DT)
    # It really walked: the commands moved it (several decimetres).
    travel = np.linalg.norm(np.diff(r.episode["base_pos_world"][:, 0:2], axis=0), axis=1).sum()
    assert travel > 0.5


@pytest.mark.parametrize("name", RUNS)
def test_tracks_the_commanded_twist(name, request):
    r: Run = request.getfixturevalue(name)
    ep = r.episode
    lin, ang = gait_metrics.twist_tracking_errors(ep["t"], ep["base_twist_base"],
                                                    ep["command_twist"], settle_s=1.0)
    commands = np.unique(ep["command_twist"], axis=0)
    print(f"{name}: commands {np.round(commands, 2).tolist()}\n  linear error per window "
          f"{np.round(lin, 3)} mean {lin.mean():.3f} m/s; yaw {np.round(ang, 3)} mean "
          f"{ang.mean():.3f} rad/s")
    assert len(lin) == round(REQUESTED_S[name] / 5.0)
    assert lin.mean() < 0.1
    assert ang.mean() < 0.15


@pytest.mark.parametrize("name", RUNS)
def test_swing_and_full_stance_last_as_commanded(name, request):
    r: Run = request.getfixturevalue(name)
    contact = r.episode["contact"]
    swings = gait_metrics.swing_durations_s(contact, DT)
    stances = gait_metrics.full_stance_durations_s(contact, DT)
    print(f"{name}: swing median {np.median(swings):.4f} s (n {swings.size}), full stance "
          f"median {np.median(stances):.4f} s (n {stances.size})")
    assert swings.size >= 0.9 * 2 * REQUESTED_S[name] / (r.config.swing_s + r.config.stance_s)
    assert abs(np.median(swings) - r.config.swing_s) <= 0.010
    assert stances.size >= 6
    assert abs(np.median(stances) - r.config.stance_s) <= 0.010


@pytest.mark.parametrize("name", RUNS)
def test_feet_rise_to_the_step_height(name, request):
    r: Run = request.getfixturevalue(name)
    apex = gait_metrics.apex_clearances_m(r.feet_z, r.episode["contact"],
                                            get_robot(r.robot).foot_radius_m, DT)
    print(f"{name}: apex clearance median {np.median(apex):.4f} m, min {apex.min():.4f}, "
          f"max {apex.max():.4f} (n {apex.size})")
    assert apex.size >= 4 * 6
    assert np.all(np.abs(apex - r.config.step_height_m) <= 0.02)


def test_a_lateral_push_of_8_newton_seconds_while_walking_does_not_make_it_fall():
    # 80 N for 0.1 s along the base's y axis: to the left early in a swing, later to the right.
    pushes = ((3.3, 80.0), (4.75, -80.0))
    pushed = run("anymal_b", 7.0, seed=10, command=(0.3, 0.0, 0.0), pushes=pushes)
    assert pushed.fell is None, pushed.fell
    # The pushes were felt: against the same walk without them, the lateral velocity jumps.
    calm = run("anymal_b", 7.0, seed=10, command=(0.3, 0.0, 0.0))
    t = pushed.episode["t"]
    dvy = pushed.episode["base_twist_base"][:, 1] - calm.episode["base_twist_base"][:, 1]
    for t_push, force in pushes:
        after = (t > t_push) & (t < t_push + 0.3)
        print(f"push {force:+.0f} N at {t_push} s: lateral velocity change "
              f"{dvy[after].min():+.2f} .. {dvy[after].max():+.2f} m/s")
        assert (np.sign(force) * dvy[after]).max() > 0.15
    # And it walks on at the command.
    late = t > 6.0
    assert np.mean(pushed.episode["base_twist_base"][late, 0]) == pytest.approx(0.3, abs=0.1)
