import numpy as np

from vaeloco.services.sim.drives import (
    DriveConfig,
    DriveMode,
    DriveSetpoint,
    DriveSupervisor,
    drive_torque,
)
from vaeloco.shared.messages import JointCommand


def command(k: int, q_ref: float = 0.1) -> JointCommand:
    z = np.zeros(12)
    return JointCommand(k=k, seq=k, tau_ff=np.full(12, 1.0), q_ref=np.full(12, q_ref), qd_ref=z,
                        kp=np.full(12, 50.0), kd=np.full(12, 1.0))


def test_drive_law_and_saturation():
    sp = DriveSetpoint(tau_ff=np.full(12, 2.0), q_ref=np.full(12, 0.5), qd_ref=np.full(12, 1.0),
                       kp=np.full(12, 10.0), kd=np.full(12, 2.0))
    tau = drive_torque(sp, q=np.zeros(12), qd=np.zeros(12), torque_limit_nm=40.0)
    np.testing.assert_allclose(tau, 2.0 + 10.0 * 0.5 + 2.0 * 1.0)
    big = DriveSetpoint(np.zeros(12), np.full(12, 10.0), np.zeros(12), np.full(12, 100.0),
                        np.zeros(12))
    np.testing.assert_allclose(drive_torque(big, -np.ones(12), np.zeros(12), 40.0), 40.0)
    np.testing.assert_allclose(drive_torque(big, np.full(12, 20.0), np.zeros(12), 80.0), -80.0)


def test_supervisor_freeze_command_hold_then_damping_when_commands_stop():
    q_stand = np.linspace(-0.8, 0.8, 12)
    sup = DriveSupervisor(q_stand, DriveConfig(stale_after_s=0.05, hold_s=1.0, hold_blend_s=0.5))
    sp, entered = sup.setpoint(0.0)
    assert sup.mode is DriveMode.FREEZE and entered is None
    np.testing.assert_array_equal(sp.q_ref, q_stand)
    sup.accept(command(0), t_s=0.0)
    sp, entered = sup.setpoint(0.04)
    assert sup.mode is DriveMode.COMMAND and entered is None
    np.testing.assert_array_equal(sp.q_ref, 0.1)
    sp, entered = sup.setpoint(0.051)
    assert sup.mode is DriveMode.HOLD and entered is DriveMode.HOLD
    # Holding: the last commanded pose with the freeze gains, easing into the stance.
    np.testing.assert_allclose(sp.q_ref, 0.1, atol=3e-3)  # 1 ms into the 0.5 s blend
    assert (sp.kp == 200.0).all() and not sp.qd_ref.any()
    sp, entered = sup.setpoint(0.05 + 0.25)
    assert entered is None  # reported once
    np.testing.assert_allclose(sp.q_ref, 0.5 * 0.1 + 0.5 * q_stand)
    np.testing.assert_allclose(sp.tau_ff, 0.5)  # the feed-forward fades out with it
    sp, _ = sup.setpoint(0.05 + 0.9)
    np.testing.assert_allclose(sp.q_ref, q_stand)
    assert not sp.tau_ff.any()
    sp, entered = sup.setpoint(0.05 + 1.01)
    assert sup.mode is DriveMode.DAMPING and entered is DriveMode.DAMPING
    assert not sp.kp.any() and sp.kd.all()
    _, entered = sup.setpoint(1.2)
    assert entered is None
    sup.accept(command(30), t_s=1.3)
    assert sup.mode is DriveMode.COMMAND
    sup.freeze()
    assert sup.mode is DriveMode.FREEZE


def test_a_fresh_command_ends_the_hold_at_once():
    sup = DriveSupervisor(np.zeros(12), DriveConfig(stale_after_s=0.05, hold_s=1.0))
    sup.accept(command(0), t_s=0.0)
    sup.setpoint(0.2)
    assert sup.mode is DriveMode.HOLD
    sup.accept(command(80, q_ref=0.3), t_s=0.2)
    sp, entered = sup.setpoint(0.2)
    assert sup.mode is DriveMode.COMMAND and entered is None
    np.testing.assert_array_equal(sp.q_ref, 0.3)
