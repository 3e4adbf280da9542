"""Where an experiment's results go: its figure and its numbers, side by side in one folder."""

from __future__ import annotations

import json
import os
import resource
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

_LOADED_S = time.monotonic()


def _process_age_s() -> float:
    """Wall seconds since this process started (Linux's /proc; elsewhere since this module was
    loaded, which an experiment command does as it starts)."""
    try:
        started_ticks = int(Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()[19])
        uptime_s = float(Path("/proc/uptime").read_text().split()[0])
        return uptime_s - started_ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return time.monotonic() - _LOADED_S


def cost_so_far() -> dict[str, float | int]:
    """What the experiment has cost until now: CPU seconds of this process (every thread) and of
    its finished children (the ablation's workers, each `vaeloco up`), and wall seconds since
    it started, on a machine of ``cores`` CPUs."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return {"cpu_s": round(own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime, 1),
            "wall_s": round(_process_age_s(), 1), "cores": os.cpu_count() or 0}


def write_results(out_dir: Path, name: str, result: dict[str, Any],
                  plot: Callable[[dict[str, Any], Path], None],
                  drop_from_runs: str | tuple[str, ...] = ()) -> Path:
    """``<name>.png`` (drawn by ``plot``) and ``<name>.json`` in ``out_dir``; ``drop_from_runs``
    names the bulky per-run entries (raw samples, traces) the figure needs but the JSON does
    not. The JSON also holds what the run cost (:func:`cost_so_far`)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    plot(result, out_dir / f"{name}.png")
    result = {**result, "cost": cost_so_far()}
    drop = (drop_from_runs,) if isinstance(drop_from_runs, str) else drop_from_runs
    if drop:
        result = {**result, "runs": {run: {k: v for k, v in values.items() if k not in drop}
                                     for run, values in result["runs"].items()}}
    (out_dir / f"{name}.json").write_text(json.dumps(result, indent=1))
    return out_dir
