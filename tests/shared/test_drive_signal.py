"""Drive signal (paper eqs. 7-9): exact timing of holds and swings, continuity under changes."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from shared.drive_signal import DriveSignal, hold_ticks, swing_ticks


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
    round(stance_s 400) ticks, every swing at a fixed swing_s lasts swing_s 400 ticks (+1)."""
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
                assert math.floor(n) <= length <= math.ceil(n) + 1
            else:
                assert length == hold_ticks(stance_s)
                assert all(holding[i:i + length])
        i += length
