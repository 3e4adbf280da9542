"""``vaeloco report RUN.mcap --video run.mp4``: the run replayed from its log and filmed.

The recorded ``sim/state`` stream (base pose and joint angles) is written into a MuJoCo model of
the same robot, frame by frame at ``fps`` of robot time, and rendered off-screen (without a
display vaeloco picks ``MUJOCO_GL=osmesa``, Debian's ``libosmesa6``, on the CPU; ``egl`` uses a
GPU). The camera
follows the base from behind and to the side; a 0.5 m grid on the ground shows how far it walked.
Frames are encoded to H.264 (MPEG-4 Part 2 where the codec is missing) with PyAV.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tqdm import tqdm

from vaeloco import log
from vaeloco.shared.robots import get_robot, mj_indices

DEFAULT_FPS = 30
GRID_SPACING_M = 0.5
GRID_HALF_EXTENT_M = 6.0  # grid lines around the camera's look-at point
ROBOT_RGBA = (0.85, 0.45, 0.1, 1.0)
GROUND_RGBA = (0.75, 0.75, 0.72, 1.0)
GRID_RGBA = (0.35, 0.35, 0.35, 1.0)


def frame_indices(t_s: np.ndarray, fps: float) -> np.ndarray:
    """For each video frame (every 1/fps s of robot time), the index of the latest state."""
    times = np.arange(t_s[0], t_s[-1] + 1e-9, 1.0 / fps)
    return np.clip(np.searchsorted(t_s, times, side="right") - 1, 0, len(t_s) - 1)


def _add_grid(scene, center_xy: np.ndarray) -> None:
    """Ground lines every GRID_SPACING_M around ``center_xy`` (MuJoCo user geoms)."""
    import mujoco

    origin = np.round(center_xy / GRID_SPACING_M) * GRID_SPACING_M
    offsets = np.arange(-GRID_HALF_EXTENT_M, GRID_HALF_EXTENT_M + 1e-9, GRID_SPACING_M)
    for axis in (0, 1):
        for offset in offsets:
            if scene.ngeom >= scene.maxgeom:
                return
            start, end = np.zeros(3), np.zeros(3)
            start[axis] = end[axis] = origin[axis] + offset
            start[1 - axis] = origin[1 - axis] - GRID_HALF_EXTENT_M
            end[1 - axis] = origin[1 - axis] + GRID_HALF_EXTENT_M
            start[2] = end[2] = 0.001
            geom = scene.geoms[scene.ngeom]
            mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3),
                                np.eye(3).ravel(), np.array(GRID_RGBA, dtype=np.float32))
            mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_LINE, 2.0, start, end)
            scene.ngeom += 1


def render_video(mcap: str | Path, out: str | Path, fps: float = DEFAULT_FPS,
                 width: int = 640, height: int = 480, max_seconds: float | None = None,
                 progress: bool = True) -> int:
    """Render the run in ``mcap`` to the video ``out``; returns the number of frames."""
    import av
    import mujoco

    run = log.load(mcap, topics=["sim/state"])
    if "sim/state" not in run:
        raise ValueError(f"{mcap}: no sim/state channel to render")
    states = run.states()
    t_s = states["t"]
    if max_seconds is not None:
        t_s = t_s[t_s <= t_s[0] + max_seconds]
    robot = get_robot(run.robot)
    model = robot.make_mj_model()
    for geom_id in range(model.ngeom):
        model.geom_rgba[geom_id] = GROUND_RGBA if model.geom_bodyid[geom_id] == 0 else ROBOT_RGBA
    data = mujoco.MjData(model)
    idx = mj_indices(model)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.distance, camera.azimuth, camera.elevation = 2.2, 135.0, -20.0
    indices = frame_indices(t_s, fps)
    codec = "libx264" if "libx264" in av.codecs_available else "mpeg4"
    try:
        renderer = mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # MuJoCo raises its FatalError or the GL backend's own errors
        raise RuntimeError(f"MuJoCo cannot render here ({exc}): install an OpenGL backend, e.g. "
                           "Debian's libosmesa6 with MUJOCO_GL=osmesa, or MUJOCO_GL=egl on a "
                           "GPU") from None
    with renderer, av.open(str(out), mode="w") as container:
        stream = container.add_stream(codec, rate=round(fps))
        stream.width, stream.height, stream.pix_fmt = width, height, "yuv420p"
        for i in tqdm(indices, desc=f"video {Path(out).name}", unit="frame",
                      disable=not progress):
            base_pos = states["base_pos_world"][i]
            quat_wxyz = states["base_quat_world"][i]
            data.qpos[idx.base_qpos_adr:idx.base_qpos_adr + 3] = base_pos
            data.qpos[idx.base_qpos_adr + 3:idx.base_qpos_adr + 7] = (
                quat_wxyz / np.linalg.norm(quat_wxyz))
            data.qpos[idx.qpos_idx] = states["q"][i]
            mujoco.mj_kinematics(model, data)
            camera.lookat[:] = (base_pos[0], base_pos[1], 0.35)
            renderer.update_scene(data, camera)
            _add_grid(renderer.scene, base_pos[:2])
            frame = av.VideoFrame.from_ndarray(renderer.render(), format="rgb24")
            for packet in stream.encode(frame):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    return len(indices)
