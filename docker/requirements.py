"""Print vaeloco's run-time dependencies from pyproject.toml, one per line (the image's cached
dependency layer and the wheelhouse use the same list)."""

import sys
import tomllib
from pathlib import Path

pyproject = Path(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).parents[1] / "pyproject.toml")
print("\n".join(tomllib.loads(pyproject.read_text())["project"]["dependencies"]))
