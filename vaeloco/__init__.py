"""vaeloco: the command line and the launcher that runs the services together."""

import ctypes.util
import os


def _headless_rendering_default() -> bool:
    """MuJoCo renders through OSMesa (on the CPU) where there is no display and Debian's
    ``libosmesa6`` is installed, unless ``MUJOCO_GL`` says otherwise; MuJoCo reads it when first
    imported, so it is set before any module imports MuJoCo. True if it was set here."""
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY") \
            and ctypes.util.find_library("OSMesa"):
        os.environ["MUJOCO_GL"] = "osmesa"
        return True
    return False


# Whether MUJOCO_GL is ours rather than the user's: the launcher's services, which never render,
# get MuJoCo without GL instead (importing OSMesa's GL costs each process 0.35 s of CPU).
RENDERING_DEFAULTED = _headless_rendering_default()
