"""Episodes: a RobotState stream at 400 Hz with what was commanded, as arrays on disk.

The expert dataset is a folder of ``episode_<index>.npz`` files plus a ``dataset.json`` card.
Each file holds, for T ticks, every RobotState array field stacked (``q`` is (T, 12), ``t`` is (T,)
and so on), ``command_twist`` (T, 3: vx, vy m/s, wz rad/s, base frame), ``planned_contact``
(T, 4) and ``gait`` (T, 3: swing_s, stance_s, step_height_m), and ``meta`` (a JSON string: robot,
seed, index, fell, ...). The same arrays can be built from an MCAP log, so the analysis of a run
and of the dataset is one code path.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vaeloco.shared.messages import RobotState

STATE_ARRAYS = tuple(name for name, spec in RobotState.field_specs().items()
                     if spec.kind == "array")
STATE_SCALARS = ("k", "t")
EXTRA_ARRAYS = {"command_twist": 3, "planned_contact": 4, "gait": 3}


@dataclass
class Episode:
    """Stacked arrays of one episode; ``arrays[name]`` has T rows."""

    arrays: dict[str, np.ndarray]
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def ticks(self) -> int:
        return int(self.arrays["t"].shape[0])

    def __getitem__(self, name: str) -> np.ndarray:
        return self.arrays[name]

    def save(self, path: str | Path) -> None:
        np.savez_compressed(path, meta=np.array(json.dumps(self.meta)), **self.arrays)

    @classmethod
    def load(cls, path: str | Path) -> Episode:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files if name != "meta"}
            meta = json.loads(str(data["meta"])) if "meta" in data.files else {}
        missing = set(STATE_ARRAYS + STATE_SCALARS) - set(arrays)
        if missing:
            raise ValueError(f"{path}: not an episode, missing {sorted(missing)}")
        return cls(arrays, meta)


class EpisodeRecorder:
    """Accumulates RobotStates (and optional per-tick extras) into an :class:`Episode`."""

    def __init__(self) -> None:
        self._rows: dict[str, list[Any]] = {name: [] for name in STATE_ARRAYS + STATE_SCALARS}
        self._extras: dict[str, list[np.ndarray]] = {}

    def add(self, state: RobotState, **extras: np.ndarray) -> None:
        for name in STATE_ARRAYS + STATE_SCALARS:
            self._rows[name].append(getattr(state, name))
        for name, value in extras.items():
            self._extras.setdefault(name, []).append(np.asarray(value, dtype=float))

    def __len__(self) -> int:
        return len(self._rows["t"])

    def episode(self, **meta: Any) -> Episode:
        arrays = {name: np.asarray(rows, dtype=np.int64 if name == "k" else np.float64)
                  for name, rows in self._rows.items()}
        for name, rows in self._extras.items():
            if len(rows) != len(self):
                raise ValueError(f"extra '{name}' has {len(rows)} rows for {len(self)} states")
            arrays[name] = np.stack(rows)
        return Episode(arrays, dict(meta))
