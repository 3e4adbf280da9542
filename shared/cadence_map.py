"""A checkpoint's measured cadence map: the drive's swing that makes the robot swing as commanded.

The paper sets the drive's time period to the swing duration (§III-A: "T_k is equal to the swing
duration") and maps the drive's parameters to the gait's (§I: "mapped explicitly"). In our closed
loop the robot's measured swing is not the drive's one-for-one (with the ``paper`` recipe the
encoder infers the other latent dims, and a model pulls the gait towards the cadences it was
trained on: e.g. a drive of 0.5 s walks at 0.43 s). The map, measured per checkpoint and recipe
in closed loop (``vaeloco calibrate-cadence``: each point a lockstep run at one drive swing, the
robot's swing median from its contacts), is inverted to give the drive swing for a commanded
one. It is ours, an option (``VaePlannerConfig.cadence_map``), never on by default.

The map never drives outside the drive swings it was measured at (a command beyond them gets the
nearest end's drive): a drive swing no run has walked is not one to try on the robot.

File: ``cadence_<recipe>.json`` beside the checkpoint, format :data:`CADENCE_FORMAT`, with the
points and the checkpoint's sha256.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vaeloco.shared.model_paths import file_sha256

CADENCE_FORMAT = "vaeloco.cadence/1"


def cadence_map_path(model_path: Path, recipe: str) -> Path:
    """Where a checkpoint's cadence map for ``recipe`` lives: beside it."""
    return Path(model_path).parent / f"cadence_{recipe}.json"


@dataclass(frozen=True)
class CadenceMap:
    """Measured pairs (drive swing [s], the robot's swing [s]), kept in order of the drive; the
    measured swing must grow with the drive's (a map that folds back cannot be inverted)."""

    drive_swings_s: tuple[float, ...]
    measured_swings_s: tuple[float, ...]

    def __post_init__(self) -> None:
        drive = np.asarray(self.drive_swings_s, dtype=float)
        measured = np.asarray(self.measured_swings_s, dtype=float)
        if drive.ndim != 1 or drive.shape != measured.shape or drive.size < 2:
            raise ValueError("a cadence map needs at least two (drive, measured) pairs")
        if not (np.all(np.isfinite(drive)) and np.all(np.isfinite(measured))
                and np.all(drive > 0.0) and np.all(measured > 0.0)):
            raise ValueError("cadence map swings must be finite and > 0 s")
        order = np.argsort(drive)
        if np.any(np.diff(drive[order]) <= 0.0) or np.any(np.diff(measured[order]) <= 0.0):
            pairs = sorted(zip(drive.tolist(), measured.tolist(), strict=True))
            raise ValueError(f"the measured swing must grow with the drive swing (pairs {pairs})")
        object.__setattr__(self, "drive_swings_s", tuple(drive[order].tolist()))
        object.__setattr__(self, "measured_swings_s", tuple(measured[order].tolist()))

    def drive_swing_s(self, swing_s: float) -> float:
        """The drive swing [s] that walks at ``swing_s``: linear between the measured points,
        the nearest end's drive beyond them (never a drive swing that was not measured)."""
        return float(np.interp(swing_s, self.measured_swings_s, self.drive_swings_s))  # ends held

    def to_json(self, recipe: str, model_sha256: str, **extra: Any) -> dict[str, Any]:
        return {"format": CADENCE_FORMAT, "recipe": recipe, "model_sha256": model_sha256,
                "drive_swings_s": list(self.drive_swings_s),
                "measured_swings_s": list(self.measured_swings_s), **extra}


def load_cadence_map(model_path: Path, recipe: str) -> CadenceMap:
    """The map beside ``model_path`` for ``recipe`` (ValueError, saying what to run, when there
    is none or it is not a valid map)."""
    path = cadence_map_path(model_path, recipe)
    if not path.exists():
        raise ValueError(f"no cadence map {path}: run `vaeloco calibrate-cadence {model_path} "
                         f"--recipe {recipe}`")
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path} unreadable: {exc}") from None
    if data.get("format") != CADENCE_FORMAT or data.get("recipe") != recipe:
        raise ValueError(f"{path} is not a {CADENCE_FORMAT} map for recipe {recipe}")
    if Path(model_path).exists() and data.get("model_sha256") != file_sha256(Path(model_path)):
        raise ValueError(f"{path} was measured for another version of {model_path}: run "
                         f"`vaeloco calibrate-cadence {model_path} --recipe {recipe}` again")
    try:
        return CadenceMap(tuple(float(v) for v in data["drive_swings_s"]),
                          tuple(float(v) for v in data["measured_swings_s"]))
    except (KeyError, TypeError) as exc:
        raise ValueError(f"{path}: {exc}") from None


def fit_points(rows: list[dict[str, Any]]) -> CadenceMap:
    """The map from calibration rows (``drive_swing_s``, ``measured_swing_s``, ``fell``): of the
    rows that walked, the most that can be kept with the measured swing growing with the drive's
    (a point that breaks the order, e.g. a run that slipped a step, is left out)."""
    usable = sorted((r for r in rows if r["fell"] is None
                     and math.isfinite(r["measured_swing_s"])), key=lambda r: r["drive_swing_s"])
    # Longest increasing subsequence of the measured swings (n is a dozen: O(n^2) is fine).
    best_before: list[int] = []
    length: list[int] = []
    for i, row in enumerate(usable):
        length.append(1)
        best_before.append(-1)
        for j in range(i):
            if usable[j]["measured_swing_s"] < row["measured_swing_s"] and \
                    length[j] + 1 > length[i]:
                length[i], best_before[i] = length[j] + 1, j
    kept: list[dict[str, Any]] = []
    i = max(range(len(usable)), key=lambda n: length[n]) if usable else -1
    while i >= 0:
        kept.append(usable[i])
        i = best_before[i]
    kept.reverse()
    return CadenceMap(tuple(r["drive_swing_s"] for r in kept),
                      tuple(r["measured_swing_s"] for r in kept))
