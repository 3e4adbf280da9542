"""Where the shipped VAE checkpoints live: the package data ``vaeloco.models`` (the repository's
``models/`` folder), found through :mod:`importlib.resources` so that an installed wheel, an
editable install and the Docker image all load the same files from any working directory."""

from __future__ import annotations

import hashlib
import os
from importlib.resources import files
from pathlib import Path

MODELS_DIR = Path(str(files("vaeloco.models")))
# The planner's and the monitor's default: the paper's smallest model that transferred (§V-C),
# retrained with the per-feature std floors of vaeloco.shared.features, walked with the
# quadrature recipe.
DEFAULT_MODEL = MODELS_DIR / "anymal_b_l6_w128" / "model.pt"
# The paper's size (Table I "O"), trained on the time-scaled 96-minute data: walks with the
# paper's recipe (z[d] alone) and our cadence map (models/README.md).
ORIGINAL_MODEL = MODELS_DIR / "anymal_b_l125_w256" / "model.pt"
REPOSITORY_DIR = MODELS_DIR.parent  # in a checkout; in an installed wheel, the site-packages


def path_for_results(path: str | Path) -> str:
    """How a result file names a model or a log: relative to the repository (or else to the
    working directory) when it lies inside, so committed results name no machine's folders."""
    path = Path(os.path.abspath(path))  # not resolved: a link into the repository keeps its name
    for base in (REPOSITORY_DIR, Path.cwd()):
        try:
            return str(path.relative_to(os.path.abspath(base)))
        except ValueError:
            continue
    return str(path)


def file_sha256(path: Path) -> str:
    """The sha256 of a file (what calibrations beside a checkpoint record of it)."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
