"""``vaeloco calibrate``: the monitor's ELBO threshold from nominal walking (paper §V-H: walk the
robot normally for 2 min while recording the ELBO; the threshold sits above what it showed).

The whole system runs in one process in lockstep (:func:`vaeloco.loops.walk_loop`: sim,
planner, WBC, operator and monitor cores), with the monitor detecting nothing and responding
never. Nominal walking (ours): the planner's nominal gait, and a twist command drawn uniformly
from the dataset's ranges every ``resample_s`` (``commands="random"``, what the data were made
with, paper §IV-A) or standing still in the gait (``"none"``). Every ELBO sample the monitor
would have judged (armed: walking, after its warm-up) counts. The threshold is
``(1 + margin) x`` the largest one, rounded up to 0.1. It is written with the statistics, the
walking mode and the planner to ``monitor.json`` beside the checkpoint, which the monitor loads
by default.

A robot that falls during calibration is not walking nominally: nothing is written.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from vaeloco.closed_loop import ClosedLoop
from vaeloco.dataset import COMMAND_RANGES
from vaeloco.loops import WalkConfig, walk_loop
from vaeloco.services.monitor.core import (
    CALIBRATION_FORMAT,
    DEFAULT_MODEL,
    PAPER_THRESHOLD,
    MonitorConfig,
    calibration_path,
    file_sha256,
)
from vaeloco.shared.clock import CONTROL_RATE_HZ

NO_THRESHOLD = 1e12  # what the monitor compares with while calibrating (never crossed)
PERCENTILES = (50, 90, 99, 99.9)
PROGRESS_TICKS = round(CONTROL_RATE_HZ)  # the progress bar moves every simulated second


def summary(values: np.ndarray) -> dict[str, float]:
    """min, mean, percentiles and max of a series."""
    values = np.asarray(values, dtype=float)
    out = {"min": float(values.min()), "mean": float(values.mean())}
    out.update({f"p{p:g}": float(np.percentile(values, p)) for p in PERCENTILES})
    out["max"] = float(values.max())
    return out


def nominal_walk(loop: ClosedLoop, seconds: float, seed: int, commands: str = "random",
                 resample_s: float = 5.0, progress: bool = False,
                 desc: str = "walking") -> dict[str, Any]:
    """Walk ``loop`` nominally for ``seconds`` of robot time; returns the armed ELBO samples
    (arrays ``k``, ``elbo``, ``kl``, ``recon``), the events and the fall (or None)."""
    if commands not in ("random", "none"):
        raise ValueError(f"commands must be 'random' or 'none', not {commands!r}")
    rng = np.random.default_rng(seed)
    ticks = round(seconds * CONTROL_RATE_HZ)
    resample = max(1, round(resample_s * CONTROL_RATE_HZ))
    rows: list[tuple[int, float, float, float]] = []
    events: list[dict[str, Any]] = []
    twists: list[list[float]] = []
    fell = None
    bar = tqdm(total=ticks, desc=desc, unit="tick", disable=not progress, mininterval=1.0)
    for i in range(ticks):
        if commands == "random" and i % resample == 0:
            twist = [float(rng.uniform(*bounds)) for bounds in COMMAND_RANGES.values()]
            loop.set_twist(*twist)
            twists.append([i / CONTROL_RATE_HZ, *twist])
        record = loop.step()
        sample = record.monitor.sample
        if sample is not None and sample.armed:
            rows.append((sample.k, sample.elbo, sample.kl, sample.recon))
        if record.monitor.event is not None:
            events.append({"k": record.monitor.event.k, "kind": record.monitor.event.kind,
                           "elbo": record.monitor.event.elbo})
        if (i + 1) % PROGRESS_TICKS == 0:
            bar.update(PROGRESS_TICKS)
        if record.fell is not None:
            fell = {"t_s": float(record.state.t), "reason": record.fell}
            break
    bar.close()
    data = np.array(rows, dtype=float).reshape(-1, 4)
    return {"k": data[:, 0].astype(int), "elbo": data[:, 1], "kl": data[:, 2],
            "recon": data[:, 3], "events": events, "fell": fell, "twists": twists}


def _commit() -> str:
    """The checked-out commit (with "+dirty" if the tree has changes), or "" outside git."""
    import subprocess

    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, check=False, cwd=Path(__file__).parent).stdout.strip()
        status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                                capture_output=True, text=True, check=False,
                                cwd=Path(__file__).parent).stdout.splitlines()
        dirty = [line for line in status if not line.endswith("monitor.json")]  # our output
    except OSError:
        return ""
    return head + ("+dirty" if head and dirty else "")


def threshold_from(max_elbo: float, margin: float) -> float:
    """(1 + margin) x the nominal maximum, rounded up to 0.1."""
    return math.ceil(10.0 * (1.0 + margin) * max_elbo) / 10.0


def calibrate(robot: str = "anymal_b", minutes: float = 2.0, planner: str = "vae",
              model_path: Path = DEFAULT_MODEL, seed: int = 0, commands: str = "random",
              margin: float = 0.2, resample_s: float = 5.0, swing_s: float | None = None,
              write: bool = True, progress: bool = True) -> dict[str, Any]:
    """Walk, measure, and (``write``) store ``monitor.json`` beside ``model_path``; returns it.

    ``swing_s``: walk at this swing duration instead of the planner's nominal one. The file keeps
    one entry per (robot, planner, swing, twist commands) in ``modes``; the top level is the
    latest run.
    """
    if minutes <= 0 or margin < 0:
        raise ValueError("minutes must be > 0 and margin >= 0")
    model_path = Path(model_path)
    monitor = MonitorConfig(model_path=model_path, threshold=NO_THRESHOLD, respond=False)
    loop = walk_loop(WalkConfig(robot=robot, planner=planner, seed=seed, monitor=monitor,
                               swing_s=swing_s))
    walk = nominal_walk(loop, 60.0 * minutes, seed, commands, resample_s, progress,
                        desc=f"calibrating ({planner})")
    if walk["fell"] is not None:
        raise RuntimeError(f"the robot fell at {walk['fell']['t_s']:.2f} s with the {planner} "
                           f"planner ({walk['fell']['reason']}): not nominal walking, no "
                           "threshold written")
    if walk["elbo"].size == 0:
        raise RuntimeError("no ELBO sample was armed (too short a walk?)")
    threshold = threshold_from(float(walk["elbo"].max()), margin)
    result: dict[str, Any] = {
        "format": CALIBRATION_FORMAT,
        "threshold": threshold,
        "rule": "ceil_0.1((1 + margin) * max nominal ELBO)",
        "margin": margin,
        "paper_threshold": PAPER_THRESHOLD,
        "model": model_path.name,
        "model_sha256": file_sha256(model_path),
        "robot": robot,
        "planner": planner,
        "walking": {
            "gait": {name: getattr(loop.gait0, name) for name in loop.gait0.field_specs()},
            "commands": commands,
            "command_ranges": COMMAND_RANGES if commands == "random" else None,
            "resample_s": resample_s if commands == "random" else None,
            "minutes": minutes,
            "seed": seed,
        },
        "monitor": {k: str(v) if isinstance(v, Path) else v
                    for k, v in asdict(loop.monitor.config).items()
                    if k not in ("threshold", "model_path")},
        "elbo_definition": "recon (squared error of the standardised rows k..k+19, summed over "
                           "features, mean over rows) + KL, window ending at k, z = posterior "
                           "mean; known at tick k+19",
        "samples": int(walk["elbo"].size),
        "stats": {name: summary(walk[name]) for name in ("elbo", "kl", "recon")},
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "code_commit": _commit(),
    }
    if write:
        path = calibration_path(model_path)
        result["modes"] = _merged_modes(path, result)
        path.write_text(json.dumps(result, indent=2) + "\n")
        result["path"] = str(path)
    return result


def _mode_key(entry: dict[str, Any]) -> tuple[str, str, float, str]:
    walking = entry["walking"]
    return (entry["robot"], entry["planner"], round(walking["gait"]["swing_s"], 4),
            walking.get("commands", "random"))


def _merged_modes(path: Path, result: dict[str, Any]) -> list[dict[str, Any]]:
    """The walking modes already calibrated for the same model, this one replaced or added."""
    modes: list[dict[str, Any]] = []
    if path.exists():
        try:
            old = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError):
            old = {}
        if old.get("model_sha256") == result["model_sha256"]:
            previous = old.get("modes") or [old]  # a file from before modes: one mode
            modes = [m for m in previous if _mode_key(m) != _mode_key(result)]
    entry = {k: v for k, v in result.items() if k != "modes"}
    return sorted([*modes, entry], key=lambda m: m["walking"]["gait"]["swing_s"])
