"""Drive signal (paper eqs. 7-9): exact timing of holds and swings, continuity under changes."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from vaeloco.shared.drive_signal import (
    MIN_SWING_FRACTION,
    DriveCalibration,
    DriveSignal,
    hold_ticks,
    swing_ticks,
)


def run(signal: DriveSignal, ticks: int, swing_s: float, stance_s: float,
        amplitude: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(values, unwrapped phase before each step) over ``ticks`` steps."""
    values, phases = np.empty(ticks), np.empty(ticks)
    for i in range(ticks):
        phases[i] = signal.phase_unwrapped_rad
        values[i] = signal.step(swing_s, stance_s, amplitude)
    return values, phases


def runs_of(flags: np.ndarray) -> list[tuple[bool, int]]:
    """Run-length encoding: [(flag, length), ...]."""
    out: list[tuple[bool, int]] = []
    for f in flags:
        if out and out[-1][0] == bool(f):
            out[-1] = (bool(f), out[-1][1] + 1)
        else:
            out.append((bool(f), 1))
    return out


def test_period_definition_exact() -> None:
    # swing 0.5 s, stance 75 ms (paper §IV-A): phi advances pi in 200 ticks, holds 30 ticks
    signal = DriveSignal()
    values, phases = run(signal, 4 * 230, 0.5, 0.075)
    advancing = np.diff(np.append(phases, signal.phase_unwrapped_rad)) > 0
    assert runs_of(advancing) == [(False, 30), (True, 200)] * 4
    assert swing_ticks(0.5) == 200.0 and hold_ticks(0.075) == 30
    # the drive is exactly zero at multiples of pi, positive for the first swing, then negative
    assert (values[:30] == 0.0).all() and (values[30 + 1:230] > 0).all()
    assert (values[260 + 1:460] < 0).all()
    assert math.isclose(values[30 + 100], 1.0)  # sin^3(pi / 2) at mid-swing
    assert signal.phase_unwrapped_rad == 4 * math.pi


def test_value_is_amplitude_times_sin_cubed() -> None:
    signal = DriveSignal()
    for _ in range(300):
        phi = signal.phase_rad
        value = signal.step(0.3, 0.02, 2.5)
        assert math.isclose(value, 2.5 * math.sin(phi) ** 3, abs_tol=1e-12)


def test_zero_stance_touches_each_multiple_of_pi_for_one_tick() -> None:
    signal = DriveSignal()
    values, phases = run(signal, 600, 0.125, 0.0)
    assert (np.diff(phases) > 0).all()
    on_multiple = np.isclose(np.mod(phases + 1e-12, math.pi), 0.0, atol=1e-9)
    assert on_multiple.sum() == 600 // 50 and (values[on_multiple] == 0.0).all()


def test_non_integer_swing_is_clamped_onto_the_multiple() -> None:
    signal = DriveSignal()
    values, phases = run(signal, 2000, 0.3333, 0.01)  # 133.32 ticks per swing, hold 4
    advancing = np.diff(np.append(phases, signal.phase_unwrapped_rad)) > 0
    segments = runs_of(advancing)[1:-1]
    assert {length for flag, length in segments if not flag} == {4}
    assert {length for flag, length in segments if flag} == {134}  # ceil(133.32)
    assert all(math.isclose(p / math.pi, round(p / math.pi), abs_tol=1e-12)
               for p, a in zip(phases, np.r_[True, advancing[:-1]], strict=True) if not a)


def test_amplitude_zero_is_zero() -> None:
    signal = DriveSignal()
    values, _ = run(signal, 500, 0.2, 0.05, amplitude=0.0)
    assert (values == 0.0).all()


gait = st.tuples(st.floats(0.1, 0.6), st.floats(0.0, 0.4), st.floats(0.0, 3.0),
                 st.integers(1, 300))


@settings(max_examples=60, deadline=None)
@given(st.lists(gait, min_size=1, max_size=12))
def test_phase_monotone_continuous_exact_holds_under_changes(changes) -> None:
    """Parameters change at arbitrary ticks (mid-swing, mid-hold): the phase never goes back,
    never jumps by more than the step, every hold of a fixed stance lasts exactly
    round(stance_s 400) ticks, every swing at a fixed swing_s lasts swing_s 400 ticks (+1; with
    a stance of 0 ticks consecutive swings make one run of whole swings)."""
    signal = DriveSignal()
    params, phases, holding = [], [], []
    for swing_s, stance_s, amplitude, ticks in changes:
        for _ in range(ticks):
            params.append((swing_s, stance_s))
            phases.append(signal.phase_unwrapped_rad)
            holding.append(signal.holding)
            signal.step(swing_s, stance_s, amplitude)
    phases.append(signal.phase_unwrapped_rad)
    steps = np.diff(phases)
    assert (steps >= 0).all()
    max_step = np.array([math.pi / swing_ticks(s) for s, _ in params])
    assert (steps <= max_step + 1e-12).all()
    # segments: a hold = consecutive non-advancing ticks; a swing = the advancing ticks between
    advancing = steps > 0
    i = 0
    for flag, length in runs_of(advancing):
        # a hold ends on the tick that advances: its parameters decide too
        seg = params[i:i + length + (0 if flag else 1)]
        if len(set(seg)) == 1 and i > 0 and i + length < len(params):  # constant, not cut
            swing_s, stance_s = seg[0]
            if flag:
                n = swing_ticks(swing_s)
                # a stance of 0 ticks holds nowhere: the run spans that many whole swings
                swings = max(1, round(length / n)) if hold_ticks(stance_s) == 0 else 1
                assert math.floor(swings * n) <= length <= math.ceil(swings * n) + swings
            else:
                assert length == hold_ticks(stance_s)
                assert all(holding[i:i + length])
        i += length


# --- calibrated mapping (a model's predicted swing / full-support band on the drive value) -----

CALIBRATION = DriveCalibration(swing_threshold_a=0.014, swing_threshold_b=0.003,
                               support_edge_a=0.006, support_edge_b=0.0028)


def band_runs(values: np.ndarray, cal: DriveCalibration) -> tuple[list[int], list[int]]:
    """Lengths of the runs of 'a pair in swing' and of 'inside the full-support band', the
    runs cut by the ends dropped."""
    swing = (values > cal.swing_threshold_a) | (values < -cal.swing_threshold_b)
    support = (values < cal.support_edge_a) & (values > -cal.support_edge_b)
    out = []
    for flags in (swing, support):
        runs = runs_of(flags)[1:-1]
        out.append([length for flag, length in runs if flag])
    return out[0], out[1]


def test_calibrated_swing_and_support_last_the_commanded_ticks() -> None:
    amplitude = 1.6
    for swing_s, stance_s in ((0.5, 0.075), (0.3, 0.075), (0.15, 0.2), (0.3, 0.05)):
        signal = DriveSignal(calibration=CALIBRATION)
        values, _ = run(signal, 4000, swing_s, stance_s, amplitude)
        swings, supports = band_runs(values, CALIBRATION)
        assert len(swings) >= 6 and len(supports) >= 6
        assert all(abs(n - swing_s * 400) <= 1 for n in swings), (swing_s, swings)
        assert all(abs(n - stance_s * 400) <= 2 for n in supports), (stance_s, supports)
        f_a = CALIBRATION.swing_fraction(0, amplitude)
        assert 0.8 < f_a < 0.95  # the uncalibrated swing would be this fraction of swing_s


def test_calibrated_zero_stance_keeps_the_band_crossing() -> None:
    signal = DriveSignal(calibration=CALIBRATION)
    values, phases = run(signal, 2000, 0.3, 0.0, 1.6)
    _, supports = band_runs(values, CALIBRATION)
    crossing = CALIBRATION.crossing_ticks(0, 1, 0.3, 1.6)
    assert supports and all(abs(n - crossing) <= 2 for n in supports)
    assert 0 < crossing < 0.2 * 0.3 * 400
    assert (np.diff(phases) > 0).all()  # no hold: the phase never stops


def test_calibrated_phase_rate_scales_with_the_swing_fraction() -> None:
    signal = DriveSignal(calibration=CALIBRATION)
    _, phases = run(signal, 3, 0.5, 0.0, 1.6)
    f_a = CALIBRATION.swing_fraction(0, 1.6)
    assert math.isclose(phases[2] - phases[1], math.pi * f_a / 200, rel_tol=1e-12)
    assert CALIBRATION.swing_fraction(0, 0.0) == MIN_SWING_FRACTION
    assert DriveCalibration(0.0, 0.0, 0.0, 0.0).swing_fraction(1, 1.6) == 1.0


@settings(max_examples=40, deadline=None)
@given(st.lists(gait, min_size=1, max_size=12))
def test_calibrated_phase_monotone_and_continuous_under_changes(changes) -> None:
    """Calibrated, parameters changing at arbitrary ticks: the phase never goes back, never
    steps by more than pi / (swing_s f_c), and the value stays A sin^3 of it."""
    signal = DriveSignal(calibration=CALIBRATION)
    for swing_s, stance_s, amplitude, ticks in changes:
        for _ in range(ticks):
            before, phi = signal.phase_unwrapped_rad, signal.phase_rad
            value = signal.step(swing_s, stance_s, amplitude)
            step = signal.phase_unwrapped_rad - before
            assert 0.0 <= step <= math.pi / swing_ticks(swing_s) + 1e-12
            assert math.isclose(value, amplitude * math.sin(phi) ** 3, abs_tol=1e-12)
