"""The robot in 3D for Foxglove: its URDF, the frame tree of a state and a scene of feet and forces.

:class:`RobotScene` turns a measured :class:`~vaeloco.shared.messages.RobotState` into what
Foxglove's 3D panel draws:

- ``/robot_description``: the URDF text (meshes as ``package://example-robot-data/...``, which
  Foxglove resolves with its ROS package path set to example-robot-data's ``share`` folder);
- ``foxglove.FrameTransforms``: ``world`` → ``base`` (the measured base pose) and, for every URDF
  joint, parent link → child link, from pinocchio's forward kinematics of the measured ``q``
  (moving joints every call, the fixed ones with ``include_fixed``);
- ``foxglove.SceneUpdate`` in ``world``: each foot as a sphere (dark in contact, orange in swing)
  with its measured ground reaction as an arrow (1 m per ``FORCE_ARROW_N_PER_M`` N), and each
  foot's planned path over a plan's horizon.

Timestamps are the caller's (the time the state was received), the clock Foxglove plays on.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from foxglove.messages import (
    ArrowPrimitive,
    Color,
    FrameTransform,
    FrameTransforms,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    Timestamp,
    Vector3,
)

from vaeloco.shared.geometry import rotation_matrix_from_one_quat_wxyz
from vaeloco.shared.messages import Plan, RobotState
from vaeloco.shared.robots import NUM_LEGS, get_robot

WORLD_FRAME = "world"
BASE_FRAME = "base"
FORCE_ARROW_N_PER_M = 500.0  # a 500 N ground reaction is drawn 1 m long
CONTACT_COLOR = Color(r=0.15, g=0.15, b=0.15, a=1.0)
SWING_COLOR = Color(r=1.0, g=0.55, b=0.0, a=1.0)
FORCE_COLOR = Color(r=0.1, g=0.6, b=1.0, a=0.9)
PLAN_COLOR = Color(r=0.2, g=0.8, b=0.3, a=0.9)
PLANNED_PATH_POINTS = 5  # of the horizon's 20 rows: enough for a 50 ms path


@dataclass(frozen=True)
class UrdfJoint:
    name: str
    parent_link: str
    child_link: str
    fixed: bool


def urdf_joints(urdf_text: str) -> list[UrdfJoint]:
    """Every joint of a URDF with its parent and child link, in file order."""
    root = ET.fromstring(urdf_text)
    return [UrdfJoint(j.get("name"), j.find("parent").get("link"), j.find("child").get("link"),
                      j.get("type") == "fixed") for j in root.iter("joint")]


def timestamp_of(time_ns: int) -> Timestamp:
    return Timestamp(time_ns // 1_000_000_000, time_ns % 1_000_000_000)


def _vector3(v: np.ndarray) -> Vector3:
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _quaternion_xyzw(q: np.ndarray) -> Quaternion:
    return Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))


def _quaternion_x_to(direction: np.ndarray) -> Quaternion:
    """The rotation that turns the x axis onto ``direction`` (a unit vector)."""
    x_axis = np.array([1.0, 0.0, 0.0])
    axis = np.cross(x_axis, direction)
    sin_angle, cos_angle = np.linalg.norm(axis), float(np.dot(x_axis, direction))
    if sin_angle < 1e-9:
        return Quaternion(w=1.0) if cos_angle > 0 else Quaternion(z=1.0)
    half = np.arctan2(sin_angle, cos_angle) / 2
    xyz = axis / sin_angle * np.sin(half)
    return Quaternion(x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2]), w=float(np.cos(half)))


class RobotScene:
    """Frames and scene of one robot model; not thread-safe (it owns a pinocchio Data)."""

    def __init__(self, robot_name: str) -> None:
        self.robot = get_robot(robot_name)
        self.urdf = self.robot.urdf_path.read_text()
        model = self.robot.pin_model
        self._data = model.createData()
        # URDF links are pinocchio's BODY frames (ANYmal C names some joints like their links)
        body = pin.FrameType.BODY
        self._joints = [j for j in urdf_joints(self.urdf)
                        if model.existFrame(j.parent_link, body)
                        and model.existFrame(j.child_link, body)]
        self._frame_ids = {link: model.getFrameId(link, body) for j in self._joints
                           for link in (j.parent_link, j.child_link)}

    @property
    def link_names(self) -> list[str]:
        return [BASE_FRAME, *(j.child_link for j in self._joints)]

    def transforms(self, state: RobotState, time_ns: int,
                   include_fixed: bool = False) -> FrameTransforms:
        """world → base and parent → child of every moving (and, optionally, fixed) joint."""
        model = self.robot.pin_model
        q_pin = self.robot.pin_configuration(state.base_pos_world, state.base_quat_world, state.q)
        pin.framesForwardKinematics(model, self._data, q_pin)
        stamp = timestamp_of(time_ns)
        quat_wxyz = np.asarray(state.base_quat_world) / np.linalg.norm(state.base_quat_world)
        out = [FrameTransform(timestamp=stamp, parent_frame_id=WORLD_FRAME,
                              child_frame_id=BASE_FRAME,
                              translation=_vector3(state.base_pos_world),
                              rotation=_quaternion_xyzw(quat_wxyz[[1, 2, 3, 0]]))]
        for joint in self._joints:
            if joint.fixed and not include_fixed:
                continue
            parent = self._data.oMf[self._frame_ids[joint.parent_link]]
            child = self._data.oMf[self._frame_ids[joint.child_link]]
            local = parent.actInv(child)
            out.append(FrameTransform(
                timestamp=stamp, parent_frame_id=joint.parent_link,
                child_frame_id=joint.child_link, translation=_vector3(local.translation),
                rotation=_quaternion_xyzw(pin.Quaternion(local.rotation).coeffs())))
        return FrameTransforms(transforms=out)

    def feet(self, state: RobotState, time_ns: int) -> SceneUpdate:
        """Each foot (dark in contact, orange in swing) and its ground reaction, in ``world``."""
        stamp = timestamp_of(time_ns)
        rot_world_base = rotation_matrix_from_one_quat_wxyz(state.base_quat_world)
        feet_world = (np.asarray(state.foot_pos_base).reshape(NUM_LEGS, 3) @ rot_world_base.T
                      + state.base_pos_world)
        forces_world = np.asarray(state.foot_force_world).reshape(NUM_LEGS, 3)
        diameter = 2 * self.robot.foot_radius_m
        spheres, arrows = [], []
        for leg in range(NUM_LEGS):
            in_contact = state.contact[leg] > 0.5
            spheres.append(SpherePrimitive(
                pose=Pose(position=_vector3(feet_world[leg]), orientation=Quaternion(w=1.0)),
                size=Vector3(x=diameter, y=diameter, z=diameter),
                color=CONTACT_COLOR if in_contact else SWING_COLOR))
            force_n = float(np.linalg.norm(forces_world[leg]))
            if in_contact and force_n > 1.0:
                length_m = force_n / FORCE_ARROW_N_PER_M
                arrows.append(ArrowPrimitive(
                    pose=Pose(position=_vector3(feet_world[leg]),
                              orientation=_quaternion_x_to(forces_world[leg] / force_n)),
                    shaft_length=0.8 * length_m, shaft_diameter=0.012,
                    head_length=0.2 * length_m, head_diameter=0.03, color=FORCE_COLOR))
        return SceneUpdate(entities=[SceneEntity(timestamp=stamp, frame_id=WORLD_FRAME, id="feet",
                                                 spheres=spheres, arrows=arrows)])

    def planned_feet(self, plan: Plan, time_ns: int, points: int = PLANNED_PATH_POINTS
                     ) -> SceneUpdate:
        """Each foot's planned path over the plan's horizon (``points`` rows of it), in
        ``world``; it stays drawn until the next one replaces it."""
        paths = np.asarray(plan.foot_pos_world).reshape(-1, NUM_LEGS, 3)
        rows = np.unique(np.linspace(0, len(paths) - 1, points).round().astype(int))
        lines = [LinePrimitive(type=LinePrimitiveLineType.LineStrip, thickness=0.01,
                               pose=Pose(position=Vector3(), orientation=Quaternion(w=1.0)),
                               points=[Point3(x=float(p[0]), y=float(p[1]), z=float(p[2]))
                                       for p in paths[rows, leg]],
                               color=PLAN_COLOR)
                 for leg in range(NUM_LEGS)]
        return SceneUpdate(entities=[SceneEntity(timestamp=timestamp_of(time_ns),
                                                 frame_id=WORLD_FRAME, id="planned_feet",
                                                 lines=lines)])
