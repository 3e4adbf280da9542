"""The geometry helpers: one angle-wrapping convention, rotations that agree with each other."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vaeloco.shared.geometry import (
    feet_world,
    quat_from_roll_pitch_yaw,
    quat_from_yaw,
    roll_pitch_yaw,
    rotation_2d,
    rotation_matrix_from_one_quat_wxyz,
    rotation_matrix_from_quat_wxyz,
    wrap_angle,
    yaw_of,
)


def test_wrap_angle_keeps_plus_pi_and_maps_minus_pi_to_plus_pi():
    assert wrap_angle(math.pi) == pytest.approx(math.pi, abs=0.0)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi, abs=0.0)
    assert wrap_angle(3 * math.pi) == pytest.approx(math.pi, abs=1e-12)
    assert wrap_angle(0.0) == 0.0


def test_wrap_angle_lands_in_the_half_open_range_and_keeps_the_angle():
    angles = np.linspace(-20.0, 20.0, 4001)
    wrapped = wrap_angle(angles)
    assert np.all(wrapped > -math.pi) and np.all(wrapped <= math.pi)
    np.testing.assert_allclose(np.cos(wrapped), np.cos(angles), atol=1e-12)
    np.testing.assert_allclose(np.sin(wrapped), np.sin(angles), atol=1e-12)
    inside = np.abs(angles) < math.pi - 1e-9
    np.testing.assert_allclose(wrapped[inside], angles[inside], atol=1e-14)


def test_a_scalar_and_an_array_wrap_alike():
    angles = np.array([-7.0, -math.pi, -1.0, 0.5, math.pi, 9.0])
    np.testing.assert_array_equal(wrap_angle(angles), [wrap_angle(float(a)) for a in angles])


def test_roll_pitch_yaw_round_trip():
    rng = np.random.default_rng(0)
    rpy = np.column_stack([rng.uniform(-1, 1, 50), rng.uniform(-1.4, 1.4, 50),
                           rng.uniform(-3.1, 3.1, 50)])
    quat = quat_from_roll_pitch_yaw(rpy[:, 0], rpy[:, 1], rpy[:, 2])
    np.testing.assert_allclose(roll_pitch_yaw(quat), rpy, atol=1e-12)


def test_the_single_and_batched_rotations_agree_and_yaw_reads_back():
    rng = np.random.default_rng(1)
    quats = rng.normal(size=(20, 4)) * 3.0  # not normalised: both normalise first
    batch = rotation_matrix_from_quat_wxyz(quats)
    for quat, rot in zip(quats, batch, strict=True):
        np.testing.assert_allclose(rotation_matrix_from_one_quat_wxyz(quat), rot, atol=1e-12)
    for yaw in (-3.0, -0.4, 0.0, 1.2, 3.1):
        rot = rotation_matrix_from_quat_wxyz(quat_from_yaw(yaw))
        assert yaw_of(rot) == pytest.approx(yaw, abs=1e-12)
        np.testing.assert_allclose(rot[:2, :2], rotation_2d(yaw), atol=1e-12)
        assert roll_pitch_yaw(quat_from_yaw(yaw))[2] == pytest.approx(yaw, abs=1e-12)


def test_feet_world_rotates_then_translates():
    base = np.array([[1.0, 2.0, 0.5]])
    feet_base = np.array([[0.3, 0.2, -0.5] * 4])
    world = feet_world(base, quat_from_yaw(math.pi / 2)[None], feet_base)
    np.testing.assert_allclose(world[0], np.tile([1.0 - 0.2, 2.0 + 0.3, 0.0], (4, 1)),
                               atol=1e-12)
