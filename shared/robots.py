"""Robot registry: ANYmal B and ANYmal C, for pinocchio (controller) and MuJoCo (simulator).

Both libraries load the SAME URDF from the ``example-robot-data`` package. This module is the
single place where joint orders and state conventions are mapped, so the rest of the project
only ever sees the canonical order below.

Canonical joint order (every message, every array of 12):
    legs LF, RF, LH, RH; per leg HAA, HFE, KFE  ->  LF_HAA, LF_HFE, LF_KFE, RF_HAA, ..., RH_KFE
Pinocchio orders its joints LF, LH, RF, RH (URDF tree order); all maps are built by joint name.

Frames and conventions:
    world    z up, gravity (0, 0, -9.81) m/s^2, ground plane z = 0.
    base     the URDF ``base`` link frame (x forward, y left, z up).
    base pose      ``base_pos_world`` (3,) [m] and ``base_quat_wxyz`` (4,): base in world.
    base twist     ``base_twist_base`` (6,) = (linear [m/s], angular [rad/s]) velocity of the base
                   frame origin, both expressed in the base frame (= pinocchio free-flyer v[0:6]).
    pinocchio q    (pos_world, quat x y z w, joints in pinocchio order)
    MuJoCo qpos    free joint (pos_world, quat w x y z), then joints (MuJoCo order)
    MuJoCo qvel    free joint (linear vel. in WORLD frame, angular vel. in BASE frame), joints

Foot position: the centre of the foot collision sphere. Pinocchio gets an operational frame
``<leg>_FOOT_CENTER`` there (child of the URDF ``<leg>_FOOT`` frame), MuJoCo a site of the same
name; the foot sphere geom is ``<leg>_FOOT_SPHERE`` and is centred on that site.

Inertias: MuJoCo rejects some URDF link inertias (B: the 1e-6 dummy inertia of ``base``, C: the
non positive-definite depth-camera links). The MuJoCo bodies therefore receive the composite
rigid-body inertias that pinocchio computes from the same URDF (each moving body lumped with its
fixed children, exactly what MuJoCo's ``fusestatic`` does), and the fixed links are zeroed before
fusing. Sim and controller thus share mass, centre of mass and rotational inertia exactly.
"""

from __future__ import annotations

import functools
import sys
import sysconfig
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from vaeloco.shared.geometry import rotation_matrix_from_quat_wxyz

ROBOT_NAMES: tuple[str, ...] = ("anymal_b", "anymal_c")
LEGS: tuple[str, ...] = ("LF", "RF", "LH", "RH")
NUM_LEGS = len(LEGS)
JOINTS_PER_LEG: tuple[str, ...] = ("HAA", "HFE", "KFE")
CANONICAL_JOINT_NAMES: tuple[str, ...] = tuple(f"{leg}_{j}" for leg in LEGS for j in JOINTS_PER_LEG)
NUM_JOINTS = len(CANONICAL_JOINT_NAMES)  # 12

URDF_FOOT_FRAME_NAMES: tuple[str, ...] = tuple(f"{leg}_FOOT" for leg in LEGS)
FOOT_CENTER_NAMES: tuple[str, ...] = tuple(f"{leg}_FOOT_CENTER" for leg in LEGS)
FOOT_GEOM_NAMES: tuple[str, ...] = tuple(f"{leg}_FOOT_SPHERE" for leg in LEGS)
BASE_BODY_NAME = "base"
ROOT_JOINT_NAME = "root_joint"  # pinocchio free-flyer and MuJoCo free joint
GROUND_GEOM_NAME = "ground"

GRAVITY_WORLD_MPS2 = np.array([0.0, 0.0, -9.81])
MAX_TIMESTEP_S = 1e-3
IMPRATIO = 100.0  # MuJoCo friction-to-normal constraint impedance ratio

# Contact filter: robot geoms collide with anything that has conaffinity bit 1 (the ground and
# any terrain added later) but never with each other (their own conaffinity is 0).
ROBOT_CONTYPE, ROBOT_CONAFFINITY = 1, 0
GROUND_CONTYPE, GROUND_CONAFFINITY = 0, 1

_ROBOTS_SUBDIR = Path("cmeel.prefix") / "share" / "example-robot-data" / "robots"


@dataclass(frozen=True)
class RobotSpec:
    """Static description of a registered robot.

    Attributes:
        name: registry name, one of ``ROBOT_NAMES``.
        urdf_relpath: URDF path relative to the example-robot-data ``robots`` directory.
        torque_limit_nm: symmetric joint torque limit [N*m] applied by the simulator (paper value;
            both URDFs say 80).
        q_stand: nominal standing joint angles [rad], canonical order.
    """

    name: str
    urdf_relpath: str
    torque_limit_nm: float
    q_stand: tuple[float, ...]


# The standing posture is the walking footprint (ours): each foot under its HFE joint at the
# standing width, at the height the legs at HFE 0.4 / KFE 0.8 rad would put it (so the standing
# base height, and with it the expert's walking height, is unchanged). The expert walks on that
# footprint, so a planner taking over from standing, the VAE above all, starts from the stance
# it knows. Knees point inwards (X shape): HFE + front / - hind, KFE - front / + hind.
_Q_STAND_ANYMAL_B = (0.0, 0.683, -0.885) * 2 + (0.0, -0.683, 0.885) * 2
_Q_STAND_ANYMAL_C = (0.0, 0.606, -0.852) * 2 + (0.0, -0.606, 0.852) * 2

ROBOT_SPECS: dict[str, RobotSpec] = {
    "anymal_b": RobotSpec(
        name="anymal_b",
        urdf_relpath="anymal_b_simple_description/robots/anymal.urdf",
        torque_limit_nm=40.0,
        q_stand=_Q_STAND_ANYMAL_B,
    ),
    "anymal_c": RobotSpec(
        name="anymal_c",
        urdf_relpath="anymal_c_simple_description/urdf/anymal.urdf",
        torque_limit_nm=80.0,
        q_stand=_Q_STAND_ANYMAL_C,
    ),
}


def example_robot_data_dir() -> Path:
    """Return the ``example-robot-data`` robots directory of the installed PyPI package.

    Looks for ``cmeel.prefix/share/example-robot-data/robots`` in the interpreter's
    site-packages (``sysconfig`` paths, then ``sys.path``). Nothing is downloaded.

    Raises:
        FileNotFoundError: if the package data is not installed.
    """
    roots = [sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"], *sys.path]
    for root in roots:
        candidate = Path(root) / _ROBOTS_SUBDIR
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(
        f"example-robot-data not found: no '{_ROBOTS_SUBDIR}' under site-packages or sys.path. "
        "Install it with `pip install example-robot-data`."
    )


@dataclass(frozen=True)
class CanonicalState:
    """Robot state in the project's conventions (see module docstring).

    Attributes:
        base_pos_world: (3,) base frame origin in world [m].
        base_quat_wxyz: (4,) unit quaternion, base orientation in world, w x y z.
        base_twist_base: (6,) linear [m/s] and angular [rad/s] base velocity, in base frame.
        q: (12,) joint angles [rad], canonical order.
        qd: (12,) joint velocities [rad/s], canonical order.
    """

    base_pos_world: np.ndarray
    base_quat_wxyz: np.ndarray
    base_twist_base: np.ndarray
    q: np.ndarray
    qd: np.ndarray


def _foot_sphere_from_urdf(urdf: ET.Element, foot_link: str) -> tuple[np.ndarray, float]:
    """Centre [m] (in the foot link frame) and radius [m] of the sphere collision of a foot link."""
    for link in urdf.iter("link"):
        if link.get("name") != foot_link:
            continue
        for collision in link.iter("collision"):
            sphere = collision.find("geometry/sphere")
            if sphere is None:
                continue
            origin = collision.find("origin")
            xyz = origin.get("xyz", "0 0 0") if origin is not None else "0 0 0"
            return np.array([float(v) for v in xyz.split()]), float(sphere.get("radius"))
    raise ValueError(f"URDF link '{foot_link}' has no sphere collision")


class Robot:
    """A registered robot: pinocchio model, MuJoCo model factory and canonical-order maps.

    Use ``get_robot(name)``; construction parses the URDF and is cached there.

    Attributes:
        spec: the ``RobotSpec``.
        urdf_path: absolute URDF path.
        pin_model: pinocchio model with free-flyer root ``root_joint`` and the extra operational
            frames ``<leg>_FOOT_CENTER`` (do not mutate; create your own ``pin.Data``).
        mass_kg: total mass [kg].
        torque_limit_nm: joint torque limit [N*m].
        foot_radius_m: radius of the foot spheres [m].
        foot_center_in_foot_frame_m: (3,) sphere centre in the URDF ``<leg>_FOOT`` frame [m].
        q_stand: (12,) nominal standing joint angles [rad], canonical order.
        base_height_stand_m: base height [m] that, with level base and ``q_stand``, puts all foot
            sphere centres at z = ``foot_radius_m`` (spheres touching the ground z = 0).
        pin_q_idx: (12,) index into pinocchio q of each canonical joint.
        pin_v_idx: (12,) index into pinocchio v of each canonical joint.
        foot_frame_ids: (4,) pinocchio frame ids of ``<leg>_FOOT_CENTER``, leg order ``LEGS``.
    """

    def __init__(self, spec: RobotSpec) -> None:
        self.spec = spec
        self.urdf_path = example_robot_data_dir() / spec.urdf_relpath
        if not self.urdf_path.is_file():
            raise FileNotFoundError(f"URDF of '{spec.name}' not found: {self.urdf_path}")
        self.torque_limit_nm = spec.torque_limit_nm

        model = pin.buildModelFromUrdf(str(self.urdf_path), pin.JointModelFreeFlyer())
        urdf = ET.parse(self.urdf_path).getroot()
        centers, radii = [], []
        for foot in URDF_FOOT_FRAME_NAMES:
            center, radius = _foot_sphere_from_urdf(urdf, foot)
            centers.append(center)
            radii.append(radius)
        if max(radii) - min(radii) > 1e-12 or np.ptp(centers, axis=0).max() > 1e-12:
            raise ValueError(f"{spec.name}: feet spheres differ between legs")
        self.foot_radius_m = radii[0]
        self.foot_center_in_foot_frame_m = centers[0]

        foot_frame_ids = []
        for urdf_foot, center_name in zip(URDF_FOOT_FRAME_NAMES, FOOT_CENTER_NAMES, strict=True):
            if not model.existFrame(urdf_foot):
                raise ValueError(f"{spec.name}: URDF has no foot frame '{urdf_foot}'")
            foot = model.frames[model.getFrameId(urdf_foot)]
            placement = foot.placement * pin.SE3(np.eye(3), self.foot_center_in_foot_frame_m)
            frame = pin.Frame(
                center_name,
                foot.parentJoint,
                model.getFrameId(urdf_foot),
                placement,
                pin.FrameType.OP_FRAME,
            )
            foot_frame_ids.append(model.addFrame(frame))
        self.pin_model = model
        self.foot_frame_ids: tuple[int, ...] = tuple(foot_frame_ids)
        self.mass_kg = float(pin.computeTotalMass(model))

        joint_ids = [model.getJointId(name) for name in CANONICAL_JOINT_NAMES]
        if any(jid >= model.njoints for jid in joint_ids):
            raise ValueError(f"{spec.name}: URDF lacks some of {CANONICAL_JOINT_NAMES}")
        self.pin_q_idx = np.array([model.idx_qs[jid] for jid in joint_ids])
        self.pin_v_idx = np.array([model.idx_vs[jid] for jid in joint_ids])

        self.q_stand = np.array(spec.q_stand)
        feet_z = self.foot_positions_world(
            self.pin_configuration(np.zeros(3), np.array([1.0, 0, 0, 0]), self.q_stand)
        )[:, 2]
        if np.ptp(feet_z) > 1e-9:
            raise ValueError(f"{spec.name}: standing pose feet not level: {feet_z}")
        self.base_height_stand_m = float(self.foot_radius_m - feet_z.mean())

    # ------------------------------------------------------------------ pinocchio side

    def pin_configuration(
        self, base_pos_world: np.ndarray, base_quat_wxyz: np.ndarray, q: np.ndarray
    ) -> np.ndarray:
        """Pinocchio configuration (nq = 19) from base pose and canonical joint angles [rad].

        The quaternion is normalised and reordered to pinocchio's x y z w.
        """
        quat = np.asarray(base_quat_wxyz, dtype=float)
        quat = quat / np.linalg.norm(quat)
        q_pin = np.zeros(self.pin_model.nq)
        q_pin[0:3] = base_pos_world
        q_pin[3:7] = quat[[1, 2, 3, 0]]
        q_pin[self.pin_q_idx] = q
        return q_pin

    def pin_velocity(self, base_twist_base: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Pinocchio velocity (nv = 18) from base twist (lin, ang; base frame) and qd [rad/s]."""
        v_pin = np.zeros(self.pin_model.nv)
        v_pin[0:6] = base_twist_base
        v_pin[self.pin_v_idx] = qd
        return v_pin

    def pin_to_canonical(self, q_pin: np.ndarray, v_pin: np.ndarray) -> CanonicalState:
        """Inverse of ``pin_configuration`` / ``pin_velocity``."""
        return CanonicalState(
            base_pos_world=np.array(q_pin[0:3]),
            base_quat_wxyz=np.array(q_pin[[6, 3, 4, 5]]),
            base_twist_base=np.array(v_pin[0:6]),
            q=np.array(q_pin[self.pin_q_idx]),
            qd=np.array(v_pin[self.pin_v_idx]),
        )

    def foot_positions_world(self, q_pin: np.ndarray) -> np.ndarray:
        """(4, 3) foot sphere centres in world [m], leg order ``LEGS``, from pinocchio q.

        Convenience for setup and tests (allocates a ``pin.Data``); controllers should run
        kinematics on their own data.
        """
        data = self.pin_model.createData()
        pin.framesForwardKinematics(self.pin_model, data, q_pin)
        return np.array([data.oMf[fid].translation for fid in self.foot_frame_ids])

    def stand_state(self) -> CanonicalState:
        """Nominal standing state: level base at ``base_height_stand_m`` above (0, 0), at rest."""
        return CanonicalState(
            base_pos_world=np.array([0.0, 0.0, self.base_height_stand_m]),
            base_quat_wxyz=np.array([1.0, 0.0, 0.0, 0.0]),
            base_twist_base=np.zeros(6),
            q=self.q_stand.copy(),
            qd=np.zeros(NUM_JOINTS),
        )

    # ------------------------------------------------------------------ MuJoCo side

    def make_mj_model(
        self, timestep_s: float = 0.0005, ground_friction: float = 0.8
    ) -> mujoco.MjModel:
        """Build a fresh MuJoCo model from the URDF (a few ms; each call returns a new model).

        Contents: the URDF collision primitives (visuals discarded, fixed links fused into their
        moving parent), pinocchio's composite inertias (see module docstring), a free joint
        ``root_joint`` on ``base``, URDF joint ranges kept (as in pinocchio's position limits),
        no damping / armature / friction loss / actuator force range, one unlimited ``motor``
        actuator per joint in canonical order (``ctrl`` = joint torque [N*m]; the simulator
        clips), foot sites ``<leg>_FOOT_CENTER``, an infinite ground plane ``ground`` at z = 0
        whose friction is used for every contact, gravity -9.81 m/s^2 along world z, elliptic
        friction cones with ``impratio`` 100, default (Euler) integrator. Robot geoms collide with
        the ground only (no self-collisions).

        Args:
            timestep_s: integration step [s], 0 < timestep_s <= 1e-3.
            ground_friction: sliding friction coefficient of robot-ground contacts [-].
        """
        if not 0.0 < timestep_s <= MAX_TIMESTEP_S:
            raise ValueError(f"timestep_s must be in (0, {MAX_TIMESTEP_S}], got {timestep_s}")
        if ground_friction <= 0.0:
            raise ValueError(f"ground_friction must be > 0, got {ground_friction}")

        spec = mujoco.MjSpec.from_file(str(self.urdf_path))
        spec.modelname = self.spec.name
        spec.option.timestep = timestep_s
        spec.option.gravity = GRAVITY_WORLD_MPS2
        # Elliptic cones with a high impratio (as MuJoCo Menagerie's quadrupeds): without them the
        # soft contacts let standing feet creep outwards by ~1 cm/s at friction 0.8.
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        spec.option.impratio = IMPRATIO

        # Inertias: composite inertia of each moving body from pinocchio, zero on fixed links.
        for body in spec.bodies:
            if body.name == "world":
                continue
            if body.name == BASE_BODY_NAME:
                joint_name = ROOT_JOINT_NAME
            elif body.joints:
                joint_name = body.joints[0].name
            else:
                joint_name = None
            body.explicitinertial = True
            body.iquat = [1.0, 0.0, 0.0, 0.0]
            if joint_name is None:
                body.mass = 0.0
                body.ipos = np.zeros(3)
                body.inertia = np.zeros(3)
                body.fullinertia = [np.nan, 0.0, 0.0, 0.0, 0.0, 0.0]  # nan: "not given"
                continue
            inertia = self.pin_model.inertias[self.pin_model.getJointId(joint_name)]
            i_com = inertia.inertia  # about the centre of mass, joint (= body) frame axes
            body.mass = inertia.mass
            body.ipos = inertia.lever
            # MuJoCo fullinertia = (Ixx, Iyy, Izz, Ixy, Ixz, Iyz)
            body.fullinertia = i_com[[0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]]

        # Feet: name the sphere and put a site at its centre, in the URDF foot link.
        for foot, geom_name, site_name in zip(
            URDF_FOOT_FRAME_NAMES, FOOT_GEOM_NAMES, FOOT_CENTER_NAMES, strict=True
        ):
            spheres = [g for g in spec.body(foot).geoms if g.type == mujoco.mjtGeom.mjGEOM_SPHERE]
            if len(spheres) != 1:
                raise ValueError(f"{self.spec.name}: expected one sphere geom in '{foot}'")
            spheres[0].name = geom_name
            spec.body(foot).add_site(name=site_name, pos=spheres[0].pos)

        spec.body(BASE_BODY_NAME).add_freejoint(name=ROOT_JOINT_NAME)  # before fusing: base moves
        spec.fuse_static()
        _trim_shanks_to_feet(spec)

        for joint in spec.joints:
            if joint.name == ROOT_JOINT_NAME:
                continue
            joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE
            joint.damping = np.zeros(3)  # MuJoCo 4: damping polynomial coefficients
            joint.stiffness = np.zeros(3)
            joint.armature = 0.0
            joint.frictionloss = 0.0

        for geom in spec.geoms:
            geom.contype = ROBOT_CONTYPE
            geom.conaffinity = ROBOT_CONAFFINITY
        spec.worldbody.add_geom(
            name=GROUND_GEOM_NAME,
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[0.0, 0.0, 1.0],  # infinite plane
            friction=[ground_friction, 0.005, 0.0001],
            priority=1,  # its friction wins over the robot geoms' in every contact
            contype=GROUND_CONTYPE,
            conaffinity=GROUND_CONAFFINITY,
        )

        for name in CANONICAL_JOINT_NAMES:
            actuator = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            actuator.set_to_motor()
            actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
            actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_FALSE

        return spec.compile()


def _trim_shanks_to_feet(spec: mujoco.MjSpec) -> None:
    """End every cylinder / capsule of a foot-carrying body that runs into the foot sphere (its
    axis through the sphere) at the sphere's centre.

    ANYmal B's shank cylinder (radius 15 mm) reaches 23 mm below its foot sphere's centre, so its
    rim touches the ground in a loaded stance whenever the shank tilts; ANYmal C's already ends
    above it. Cut at the centre, the cylinder's end disc lies inside the sphere (radius > the
    cylinder's) and never reaches below it. Collision geometry only: the inertias are explicit.
    Call after ``fuse_static``; the geoms keep their URDF frames until compiled, so the cut is
    measured on a compiled copy (body frame) and applied along each geom's own axis.
    """
    rods: list[tuple[mujoco.MjsGeom, str]] = []
    for body in spec.bodies:
        spheres = [g for g in body.geoms if g.name in FOOT_GEOM_NAMES]
        if not spheres:
            continue
        for i, geom in enumerate(body.geoms):
            if geom.type in (mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_CAPSULE):
                geom.name = geom.name or f"{body.name}_ROD_{i}"
                rods.append((geom, spheres[0].name))
    if not rods:
        return
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    for geom, sphere in rods:
        g = model.geom(geom.name)
        axis = data.geom_xmat[g.id].reshape(3, 3)[:, 2]
        half_m = float(g.size[1])
        sphere_id = model.geom(sphere).id
        offset = data.geom_xpos[sphere_id] - data.geom_xpos[g.id]
        along_m = float(axis @ offset)
        off_axis_m = float(np.linalg.norm(offset - along_m * axis))
        if abs(along_m) >= half_m or off_axis_m >= model.geom_size[sphere_id, 0]:
            continue  # it ends before the foot centre, or does not point at the foot
        new_half_m = 0.5 * (half_m + abs(along_m))
        shift_m = np.sign(along_m) * (half_m - new_half_m)  # centre moves away from the foot
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, np.asarray(geom.quat, dtype=float))
        geom.pos = np.asarray(geom.pos, dtype=float) - shift_m * rot.reshape(3, 3)[:, 2]
        geom.size = [geom.size[0], new_half_m, geom.size[2]]


@functools.cache
def get_robot(name: str) -> Robot:
    """The registered robot ``name`` (loaded once, then cached).

    Raises:
        ValueError: for unknown names, listing the valid ones.
    """
    if name not in ROBOT_SPECS:
        raise ValueError(f"unknown robot '{name}', valid names: {', '.join(ROBOT_NAMES)}")
    return Robot(ROBOT_SPECS[name])


# ---------------------------------------------------------------------- MuJoCo index maps


@dataclass(frozen=True)
class MjIndices:
    """Canonical <-> MuJoCo index maps of a model built by ``Robot.make_mj_model``.

    Attributes:
        base_body_id: body id of ``base``.
        base_qpos_adr: qpos[adr:adr+3] base position world [m], qpos[adr+3:adr+7] quat w x y z.
        base_dof_adr: qvel[adr:adr+3] base linear velocity WORLD frame [m/s],
            qvel[adr+3:adr+6] base angular velocity BASE frame [rad/s].
        qpos_idx: (12,) qpos address of each canonical joint.
        dof_idx: (12,) qvel / qfrc address of each canonical joint.
        actuator_ids: (12,) ctrl index of each canonical joint's motor.
        foot_geom_ids: (4,) foot sphere geom ids, leg order ``LEGS``.
        foot_site_ids: (4,) foot centre site ids, leg order ``LEGS``.
        foot_body_ids: (4,) ids of the bodies carrying the feet (the shanks).
        ground_geom_id: geom id of the ground plane.
    """

    base_body_id: int
    base_qpos_adr: int
    base_dof_adr: int
    qpos_idx: np.ndarray
    dof_idx: np.ndarray
    actuator_ids: np.ndarray
    foot_geom_ids: np.ndarray
    foot_site_ids: np.ndarray
    foot_body_ids: np.ndarray
    ground_geom_id: int


def _mj_id(model: mujoco.MjModel, obj: mujoco.mjtObj, name: str) -> int:
    obj_id = mujoco.mj_name2id(model, obj, name)
    if obj_id < 0:
        raise ValueError(f"MuJoCo model has no {obj.name} named '{name}'")
    return obj_id


def mj_indices(model: mujoco.MjModel) -> MjIndices:
    """Look up the canonical index maps of ``model`` by name (call once per model)."""
    jnt, act = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_ACTUATOR
    geom, site = mujoco.mjtObj.mjOBJ_GEOM, mujoco.mjtObj.mjOBJ_SITE
    root = _mj_id(model, jnt, ROOT_JOINT_NAME)
    if model.jnt_type[root] != mujoco.mjtJoint.mjJNT_FREE:
        raise ValueError(f"'{ROOT_JOINT_NAME}' is not a free joint")
    joint_ids = [_mj_id(model, jnt, name) for name in CANONICAL_JOINT_NAMES]
    foot_site_ids = np.array([_mj_id(model, site, name) for name in FOOT_CENTER_NAMES])
    return MjIndices(
        base_body_id=_mj_id(model, mujoco.mjtObj.mjOBJ_BODY, BASE_BODY_NAME),
        base_qpos_adr=int(model.jnt_qposadr[root]),
        base_dof_adr=int(model.jnt_dofadr[root]),
        qpos_idx=np.array([model.jnt_qposadr[j] for j in joint_ids]),
        dof_idx=np.array([model.jnt_dofadr[j] for j in joint_ids]),
        actuator_ids=np.array([_mj_id(model, act, name) for name in CANONICAL_JOINT_NAMES]),
        foot_geom_ids=np.array([_mj_id(model, geom, name) for name in FOOT_GEOM_NAMES]),
        foot_site_ids=foot_site_ids,
        foot_body_ids=np.array(model.site_bodyid[foot_site_ids]),
        ground_geom_id=_mj_id(model, geom, GROUND_GEOM_NAME),
    )


def mj_state_to_canonical(idx: MjIndices, qpos: np.ndarray, qvel: np.ndarray) -> CanonicalState:
    """Canonical state from MuJoCo ``qpos`` / ``qvel`` (e.g. ``data.qpos``, ``data.qvel``)."""
    quat_wxyz = np.array(qpos[idx.base_qpos_adr + 3 : idx.base_qpos_adr + 7])
    rot_world_base = rotation_matrix_from_quat_wxyz(quat_wxyz)
    lin_vel_world = qvel[idx.base_dof_adr : idx.base_dof_adr + 3]
    ang_vel_base = qvel[idx.base_dof_adr + 3 : idx.base_dof_adr + 6]
    return CanonicalState(
        base_pos_world=np.array(qpos[idx.base_qpos_adr : idx.base_qpos_adr + 3]),
        base_quat_wxyz=quat_wxyz,
        base_twist_base=np.concatenate([rot_world_base.T @ lin_vel_world, ang_vel_base]),
        q=np.array(qpos[idx.qpos_idx]),
        qd=np.array(qvel[idx.dof_idx]),
    )


def canonical_to_mj(
    idx: MjIndices, state: CanonicalState, qpos: np.ndarray, qvel: np.ndarray
) -> None:
    """Write ``state`` into MuJoCo ``qpos`` / ``qvel`` in place (e.g. ``data.qpos``)."""
    quat_wxyz = np.asarray(state.base_quat_wxyz, dtype=float)
    quat_wxyz = quat_wxyz / np.linalg.norm(quat_wxyz)
    rot_world_base = rotation_matrix_from_quat_wxyz(quat_wxyz)
    qpos[idx.base_qpos_adr : idx.base_qpos_adr + 3] = state.base_pos_world
    qpos[idx.base_qpos_adr + 3 : idx.base_qpos_adr + 7] = quat_wxyz
    qpos[idx.qpos_idx] = state.q
    qvel[idx.base_dof_adr : idx.base_dof_adr + 3] = rot_world_base @ state.base_twist_base[0:3]
    qvel[idx.base_dof_adr + 3 : idx.base_dof_adr + 6] = state.base_twist_base[3:6]
    qvel[idx.dof_idx] = state.qd


def canonical_to_mj_ctrl(idx: MjIndices, tau_nm: np.ndarray, ctrl: np.ndarray) -> None:
    """Write canonical joint torques [N*m] into MuJoCo ``ctrl`` in place (no clipping here)."""
    ctrl[idx.actuator_ids] = tau_nm
