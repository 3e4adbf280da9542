"""``vaeloco calibrate-cadence MODEL --recipe R``: measure a checkpoint's cadence map.

Each point is a fresh lockstep run measured as an evaluation's swing row, the map off: the drive
at one swing (``VaePlanner.drive_swing_override_s``), the robot's swing median measured from the
sim's contacts. The points lie between the evaluation's swings and beyond both its ends
(:data:`DRIVE_SWINGS_S`), so an evaluation with the map judges it at swings it was not measured
at, and the map (which never drives outside its points) covers the whole contract. The result,
``cadence_<recipe>.json`` beside the checkpoint (:mod:`vaeloco.shared.cadence_map`), holds every
row and the map fitted from the ones that walked.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from tqdm import tqdm

from vaeloco.evaluate import EvaluationConfig, Run, settled_swing_row
from vaeloco.shared.cadence_map import cadence_map_path, fit_points
from vaeloco.shared.messages import GaitParams
from vaeloco.shared.model_paths import file_sha256, path_for_results

# Drive swings [s] the map is measured at: between the evaluation's rows and beyond both its ends
# (the planner drives at them directly; the operator is asked for the nearest swing it accepts).
DRIVE_SWINGS_S = (0.8, 0.7, 0.55, 0.45, 0.35, 0.28, 0.225, 0.175, 0.135, 0.11, 0.09, 0.075)


def drive_row(model_path: Path, config: EvaluationConfig, drive_swing_s: float) -> dict[str, Any]:
    """The robot's swing with the drive at ``drive_swing_s`` (one fresh lockstep run)."""
    run = Run(model_path, config)
    spec = GaitParams.field_specs()["swing_s"]
    commanded_s = min(spec.high, max(spec.low, drive_swing_s))
    run.loop.planner.drive_swing_override_s = drive_swing_s
    run.loop.request(swing_s=commanded_s)
    row = settled_swing_row(run, config, commanded_s)
    return {"drive_swing_s": drive_swing_s, "measured_swing_s": row["measured_swing_s"],
            "swings": row["swings"], "fell": row["fell"]}


def calibrate_cadence(model_path: Path, recipe: str, robot: str = "anymal_b",
                      drive_swings_s: tuple[float, ...] = DRIVE_SWINGS_S,
                      progress: bool = True) -> dict[str, Any]:
    """Measure the map, write it beside ``model_path`` and return the file's contents."""
    config = EvaluationConfig(robot=robot, recipe=recipe, cadence_map=False)
    rows = []
    bar = tqdm(drive_swings_s, desc=f"cadence map ({recipe})", unit="run", disable=not progress)
    for drive_swing_s in bar:
        bar.set_postfix_str(f"drive {drive_swing_s:g} s")
        rows.append(drive_row(model_path, config, drive_swing_s))
    cadence = fit_points(rows)  # ValueError when fewer than two points walk in order
    data = cadence.to_json(
        recipe, file_sha256(Path(model_path)), model=path_for_results(Path(model_path)),
        robot=robot, rows=rows,
        measured_with={key: value for key, value in asdict(config).items()
                       if key in ("warmup_s", "settle_s", "measure_s", "seed")},
        created=datetime.now(UTC).isoformat(timespec="seconds"))
    path = cadence_map_path(Path(model_path), recipe)
    path.write_text(json.dumps(data, indent=2) + "\n")
    return data


def table(data: dict[str, Any]) -> str:
    """The measured points as text, one row each."""
    used = set(data["drive_swings_s"])
    lines = ["drive swing [s]  measured [s]  swings  fell  in the map"]
    for row in data["rows"]:
        lines.append(f"{row['drive_swing_s']:15.3f}  {row['measured_swing_s']:12.3f}  "
                     f"{row['swings']:6d}  {row['fell'] or 'no':4s}  "
                     f"{'yes' if row['drive_swing_s'] in used else 'no'}")
    return "\n".join(lines)
