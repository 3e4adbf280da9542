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


def test_supervisor_freeze_command_then_damping_when_stale():
    q_stand = np.linspace(-0.8, 0.8, 12)
    sup = DriveSupervisor(q_stand, DriveConfig(stale_after_s=0.05))
    sp, stale = sup.setpoint(0.0)
    assert sup.mode is DriveMode.FREEZE and not stale
    np.testing.assert_array_equal(sp.q_ref, q_stand)
    sup.accept(command(0), t_s=0.0)
    sp, stale = sup.setpoint(0.04)
    assert sup.mode is DriveMode.COMMAND and not stale
    np.testing.assert_array_equal(sp.q_ref, 0.1)
    sp, stale = sup.setpoint(0.051)
    assert sup.mode is DriveMode.DAMPING and stale
    assert not sp.kp.any() and sp.kd.all()
    _, stale = sup.setpoint(0.06)
    assert not stale  # reported once
    sup.accept(command(30), t_s=0.075)
    assert sup.mode is DriveMode.COMMAND
    sup.freeze()
    assert sup.mode is DriveMode.FREEZE
