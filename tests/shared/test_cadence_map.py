"""The cadence map: measured (drive swing, robot's swing) pairs inverted to the drive swing that
walks at a commanded one; bad maps and files are refused with a reason."""

from __future__ import annotations

import json
import math

import pytest

from vaeloco.shared.cadence_map import (
    CADENCE_FORMAT,
    CadenceMap,
    cadence_map_path,
    fit_points,
    load_cadence_map,
)

# A model that walks slower than the drive at fast cadences and faster at slow ones.
MEASURED = CadenceMap(drive_swings_s=(0.1, 0.125, 0.25, 0.5, 0.6),
                      measured_swings_s=(0.124, 0.165, 0.26, 0.43, 0.50))


def test_the_map_inverts_the_measured_points() -> None:
    for drive, measured in zip(MEASURED.drive_swings_s, MEASURED.measured_swings_s, strict=True):
        assert MEASURED.drive_swing_s(measured) == pytest.approx(drive)
    # between two points: on the line between them
    assert MEASURED.drive_swing_s(0.5 * (0.26 + 0.43)) == pytest.approx(0.375)


def test_beyond_the_measured_points_the_map_keeps_to_the_drives_it_measured() -> None:
    assert MEASURED.drive_swing_s(0.6) == pytest.approx(0.6)  # walks 0.5 s: the slowest measured
    assert MEASURED.drive_swing_s(0.1) == pytest.approx(0.1)
    assert MEASURED.drive_swing_s(0.01) == pytest.approx(0.1)


@pytest.mark.parametrize("drive, measured", [
    ((0.1, 0.2, 0.3), (0.15, 0.3, 0.25)),  # folds back: cannot be inverted
    ((0.1, 0.1), (0.15, 0.2)),  # the same drive twice
    ((0.1, 0.2), (0.15, math.nan)),
    ((0.1, 0.2), (0.0, 0.2)),
    ((0.2,), (0.2,)),
])
def test_a_map_that_cannot_be_inverted_is_refused(drive, measured) -> None:
    with pytest.raises(ValueError, match="cadence map|measured swing"):
        CadenceMap(drive, measured)


def test_fit_keeps_the_rows_that_walked_in_order() -> None:
    rows = [{"drive_swing_s": 0.6, "measured_swing_s": 0.5, "fell": None},
            {"drive_swing_s": 0.45, "measured_swing_s": 0.41, "fell": None},
            {"drive_swing_s": 0.3, "measured_swing_s": 0.31, "fell": None},
            {"drive_swing_s": 0.2, "measured_swing_s": 0.17, "fell": None},
            {"drive_swing_s": 0.15, "measured_swing_s": 0.18, "fell": None},  # out of order
            {"drive_swing_s": 0.12, "measured_swing_s": math.nan, "fell": "base height"},
            {"drive_swing_s": 0.1, "measured_swing_s": 0.13, "fell": None}]
    fitted = fit_points(rows)  # one of 0.15 / 0.2 s goes: either breaks the order
    assert len(fitted.drive_swings_s) == 5 and 0.12 not in fitted.drive_swings_s
    assert set(fitted.drive_swings_s) >= {0.1, 0.3, 0.45, 0.6}
    assert list(fitted.measured_swings_s) == sorted(fitted.measured_swings_s)


def test_a_missing_or_foreign_file_says_what_to_run(tmp_path) -> None:
    model = tmp_path / "model.pt"
    with pytest.raises(ValueError, match="calibrate-cadence"):
        load_cadence_map(model, "paper")
    path = cadence_map_path(model, "paper")
    path.write_text("{not json")
    with pytest.raises(ValueError, match="unreadable"):
        load_cadence_map(model, "paper")
    path.write_text(json.dumps(MEASURED.to_json("quadrature", "0" * 64)))
    with pytest.raises(ValueError, match="recipe paper"):
        load_cadence_map(model, "paper")
    path.write_text(json.dumps(MEASURED.to_json("paper", "0" * 64)))
    assert load_cadence_map(model, "paper") == MEASURED
    assert json.loads(path.read_text())["format"] == CADENCE_FORMAT


def test_a_map_of_another_version_of_the_model_is_refused(tmp_path) -> None:
    from vaeloco.shared.model_paths import file_sha256

    model = tmp_path / "model.pt"
    model.write_bytes(b"weights, version 1")
    path = cadence_map_path(model, "paper")
    path.write_text(json.dumps(MEASURED.to_json("paper", file_sha256(model))))
    assert load_cadence_map(model, "paper") == MEASURED
    model.write_bytes(b"weights, version 2")
    with pytest.raises(ValueError, match="another version"):
        load_cadence_map(model, "paper")


def test_pairs_given_in_any_order_make_the_same_map() -> None:
    shuffled = CadenceMap(drive_swings_s=(0.5, 0.1, 0.6, 0.25, 0.125),
                          measured_swings_s=(0.43, 0.124, 0.50, 0.26, 0.165))
    assert shuffled == MEASURED
    assert shuffled.drive_swing_s(0.3) == MEASURED.drive_swing_s(0.3)
