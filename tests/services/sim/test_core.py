"""The sim core on the real MuJoCo ANYmal models: standing, pushes, determinism, stale commands."""

import numpy as np
import pytest

from vaeloco.services.sim.core import SimConfig, SimCore
from vaeloco.services.sim.drives import DriveConfig, DriveMode
from vaeloco.shared.messages import JointCommand, MessageError, Push, Reset
from vaeloco.shared.robots import ROBOT_NAMES, get_robot

G = 9.81
TICKS_PER_S = 400


def run(core: SimCore, seconds: float):
    return [core.step()[0] for _ in range(round(seconds * TICKS_PER_S))]


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_freeze_mode_stands_still_and_carries_the_weight(robot):
    core = SimCore(SimConfig(robot=robot))
    assert core.mode is DriveMode.FREEZE
    run(core, 0.5)  # settle from the nominal pose into the drives' static sag
    states = run(core, 5.0)
    heights = np.array([s.base_pos_world[2] for s in states])
    assert np.ptp(heights) < 0.01, f"base height varied {np.ptp(heights):.4f} m"
    assert heights.min() > 0.35
    vertical_n = np.array([s.foot_force_world.reshape(4, 3)[:, 2].sum() for s in states])
    weight_n = get_robot(robot).mass_kg * G
    assert abs(vertical_n.mean() / weight_n - 1.0) < 0.03
    assert all(s.contact.all() for s in states)


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_push_changes_momentum_by_its_impulse(robot):
    core = SimCore(SimConfig(robot=robot))
    run(core, 1.0)
    mass = get_robot(robot).mass_kg
    p_before = core.backend.linear_momentum_world()
    force = np.array([0.0, 80.0, 0.0])
    core.push(Push(force_world=force, duration_s=0.1))
    states = run(core, 0.1)
    p_after = core.backend.linear_momentum_world()
    # Newton on the whole robot: Δp = J_push + ∫ ground reaction dt + m g Δt.
    ground_impulse = sum(s.foot_force_world.reshape(4, 3).sum(axis=0) for s in states) / 400
    gravity_impulse = np.array([0.0, 0.0, -mass * G * 0.1])
    push_impulse = p_after - p_before - ground_impulse - gravity_impulse
    expected = force * 0.1
    assert np.linalg.norm(push_impulse - expected) < 0.1 * np.linalg.norm(expected)
    # ...and the robot really moved sideways.
    assert states[-1].base_twist_base[1] > 0.02


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_a_push_beyond_the_survivable_limits_needs_a_fall_test(robot):
    core = SimCore(SimConfig(robot=robot))
    run(core, 0.5)
    limits = core.push_limits
    too_long = Push(force_world=np.array([0.0, limits.horizontal_force_max_n, 0.0]),
                    duration_s=2.0)
    too_strong = Push(force_world=np.array([limits.horizontal_force_max_n + 10.0, 0.0, 0.0]),
                      duration_s=0.05)
    too_heavy = Push(force_world=np.array([0.0, 0.0, -limits.down_force_max_n - 10.0]),
                     duration_s=0.5)
    p_before = core.backend.linear_momentum_world()
    for push in (too_long, too_strong, too_heavy):
        with pytest.raises(MessageError, match="fall_test"):
            core.push(push)
    states = run(core, 0.2)
    assert abs(states[-1].base_twist_base[:2]).max() < 0.02  # nothing was applied
    assert np.linalg.norm(core.backend.linear_momentum_world() - p_before) < 1.0
    core.push(Push(force_world=too_long.force_world, duration_s=0.2, fall_test=True))
    states = run(core, 0.2)
    assert states[-1].base_twist_base[1] > 0.05  # as a fall test it is applied


def test_lockstep_runs_are_bit_for_bit_repeatable():
    def stream(seed: int) -> np.ndarray:
        core = SimCore(SimConfig(seed=seed, init_joint_noise_rad=0.02))
        rows = []
        for k in range(400):
            cmd = JointCommand(k=k, seq=k, tau_ff=np.zeros(12),
                               q_ref=core.backend.q_stand + 0.1 * np.sin(0.05 * k),
                               qd_ref=np.zeros(12), kp=np.full(12, 150.0), kd=np.full(12, 4.0))
            core.accept_command(cmd)
            if k == 200:
                core.push(Push(force_world=np.array([30.0, 0.0, 0.0]), duration_s=0.05))
            s, _ = core.step()
            rows.append(np.concatenate([s.base_pos_world, s.base_quat_world, s.q, s.qd, s.tau,
                                        s.foot_force_world]))
        return np.array(rows)

    a, b, c = stream(7), stream(7), stream(8)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 1e-6  # the seed matters, so the equality above means something


def test_stale_commands_make_the_drives_hold_then_damp_and_say_so():
    core = SimCore(SimConfig(drives=DriveConfig(hold_s=1.0)))
    run(core, 0.5)
    height_standing = core.state.base_pos_world[2]
    for _ in range(40):  # 0.1 s of a controller holding the stance
        core.accept_command(JointCommand(k=core.k, seq=core.k, tau_ff=np.zeros(12),
                                         q_ref=core.backend.q_stand, qd_ref=np.zeros(12),
                                         kp=np.full(12, 200.0), kd=np.full(12, 5.0)))
        core.step()
    assert core.mode is DriveMode.COMMAND
    events = []
    for _ in range(40):  # the controller goes silent
        events += core.step()[1]
    assert core.mode is DriveMode.HOLD
    assert len(events) == 1 and "hold" in events[0]
    run(core, 0.8)
    assert core.mode is DriveMode.HOLD
    assert core.state.base_pos_world[2] > height_standing - 0.01  # held up
    for _ in range(round(0.3 * 400)):
        events += core.step()[1]
    assert core.mode is DriveMode.DAMPING
    assert len(events) == 2 and "damping" in events[1]
    run(core, 1.5)
    assert core.state.base_pos_world[2] < height_standing - 0.05  # damping does not hold it up


def test_commands_from_the_future_or_the_past_are_refused_without_effect():
    core = SimCore()
    run(core, 0.1)
    good = JointCommand(k=core.k, seq=0, tau_ff=np.zeros(12), q_ref=core.backend.q_stand,
                        qd_ref=np.zeros(12), kp=np.full(12, 100.0), kd=np.full(12, 2.0))
    core.accept_command(good)
    core.step()
    for bad_k in (core.k + 1, good.k - 1):
        with pytest.raises(ValueError):
            core.accept_command(JointCommand(k=bad_k, seq=1, tau_ff=np.full(12, 30.0),
                                             q_ref=np.zeros(12), qd_ref=np.zeros(12),
                                             kp=np.zeros(12), kd=np.zeros(12)))
    s, _ = core.step()
    assert np.abs(s.tau).max() < 30.0  # the refused command never reached the drives


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_drive_torques_never_exceed_the_robot_limit(robot):
    core = SimCore(SimConfig(robot=robot))
    limit = get_robot(robot).torque_limit_nm
    backend = core.backend
    peak = 0.0
    for k in range(200):
        core.accept_command(JointCommand(k=k, seq=k, tau_ff=np.full(12, 3 * limit),
                                         q_ref=np.zeros(12), qd_ref=np.zeros(12),
                                         kp=np.full(12, 900.0), kd=np.zeros(12)))
        core.step()
        # What MuJoCo itself applied at the joints, not what the drive law computed.
        peak = max(peak, np.abs(backend.data.qfrc_actuator[backend.idx.dof_idx]).max())
    assert limit - 1e-9 <= peak <= limit + 1e-9


def test_reset_returns_to_the_nominal_stance_in_freeze():
    core = SimCore()
    core.push(Push(force_world=np.array([200.0, 0.0, 0.0]), duration_s=0.3, fall_test=True))
    run(core, 1.0)
    core.reset(Reset(x_m=1.0, y_m=-2.0, yaw_rad=0.5))
    assert core.mode is DriveMode.FREEZE
    np.testing.assert_allclose(core.state.base_pos_world[:2], [1.0, -2.0])
    run(core, 1.0)
    assert abs(core.state.base_pos_world[2] - get_robot("anymal_b").base_height_stand_m) < 0.02
