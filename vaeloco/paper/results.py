"""Where an experiment's results go: its figure and its numbers, side by side in one folder."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any


def write_results(out_dir: Path, name: str, result: dict[str, Any],
                  plot: Callable[[dict[str, Any], Path], None],
                  drop_from_runs: str | tuple[str, ...] = ()) -> Path:
    """``<name>.png`` (drawn by ``plot``) and ``<name>.json`` in ``out_dir``; ``drop_from_runs``
    names the bulky per-run entries (raw samples, traces) the figure needs but the JSON does
    not."""
    out_dir.mkdir(parents=True, exist_ok=True)
    plot(result, out_dir / f"{name}.png")
    drop = (drop_from_runs,) if isinstance(drop_from_runs, str) else drop_from_runs
    if drop:
        result = {**result, "runs": {run: {k: v for k, v in values.items() if k not in drop}
                                     for run, values in result["runs"].items()}}
    (out_dir / f"{name}.json").write_text(json.dumps(result, indent=1))
    return out_dir
