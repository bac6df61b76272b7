"""MJCF models of the simulated hands, composed with :mod:`dm_control.mjcf`.

Two models, both built in code (no string templates, no downloads):

* :func:`two_finger_ball` — the paper's Section 5 set-up: two fingers with flat
  fingertip pads holding a ball.  Each finger is a 6-DOF chain (three prismatic
  joints, then three revolute joints whose axes meet at the pad centre), so any
  fingertip body twist V_pf asked by eq. (22) can be realised exactly.
* :func:`three_finger_hand` — an articulated three-fingered hand in the spirit of
  the HKUST hand (one abduction and two flexion revolute joints per finger,
  hemispherical fingertips), holding a ball or a box.

Every finger is its own MJCF model attached to a site of the palm (names get the
prefix ``finger<i>/``).  Joints are driven by MuJoCo ``position`` actuators: the
fingers are position-controlled devices (paper, Section 2), and force is produced
only through the compliance layer, eq. (22).

Frames follow docs/conventions.md: the palm P is the world (z up), the fingertip
frame F_i is the site ``finger<i>/tip``; for a flat pad its origin is the centre of
the pad surface and its z axis the pad's outward normal (towards the object), so the
pad is the plane chart c(u, v) = (u, v, 0) of F_i.  For a hemispherical tip the site
is at the sphere centre.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np
from dm_control import mjcf

# Collision bits: fingertip pads and the floor collide with the object only.
_OBJECT_CONTYPE, _OBJECT_CONAFFINITY = 1, 2
_PAD_CONTYPE, _PAD_CONAFFINITY = 2, 1

GRAVITY = 9.81


@dataclass(frozen=True)
class ContactSettings:
    """MuJoCo solver and contact settings shared by the models.

    The defaults are justified by the slip measurement in docs/simulation.md
    (``sim.calibration.measure_hold_slip``): elliptic cones, ``condim=4`` on the
    fingertip pads (MuJoCo's elliptic condim-4 cone is exactly the soft-finger cone
    (f_t1² + f_t2²)/μ² + m_n²/μ_t² ≤ f_n² of grasp_forces' ``"sf"`` model),
    ``impratio`` 10 and a converged noslip solver against MuJoCo's creep (its default
    tolerance 1e-6 stops it after about 3 iterations, which leaves the held ball
    creeping at ≈ 1.3 µm/s).
    """

    timestep: float = 0.001
    cone: str = "elliptic"
    impratio: float = 10.0
    noslip_iterations: int = 10
    noslip_tolerance: float = 1e-12
    friction: float = 1.0
    torsional_friction: float = 0.005
    pad_condim: int = 4
    solref: tuple[float, float] = (0.01, 1.0)

    def __post_init__(self) -> None:
        if not self.timestep > 0:
            raise ValueError(f"timestep must be positive, got {self.timestep}")
        if self.cone not in ("elliptic", "pyramidal"):
            raise ValueError(f"cone must be 'elliptic' or 'pyramidal', got {self.cone!r}")
        if not self.impratio >= 1:
            raise ValueError(f"impratio must be >= 1, got {self.impratio}")
        if self.noslip_iterations < 0:
            raise ValueError(f"noslip_iterations must be >= 0, got {self.noslip_iterations}")
        if not self.noslip_tolerance > 0:
            raise ValueError(f"noslip_tolerance must be positive, got {self.noslip_tolerance}")
        if not self.friction > 0:
            raise ValueError(f"friction must be positive, got {self.friction}")
        if not self.torsional_friction >= 0:
            raise ValueError(f"torsional_friction must be >= 0, got {self.torsional_friction}")
        if self.pad_condim not in (1, 3, 4, 6):
            raise ValueError(f"pad_condim must be 1, 3, 4 or 6, got {self.pad_condim}")
        if not self.solref[0] >= 2 * self.timestep:
            raise ValueError(
                f"solref[0] must be at least twice the timestep ({2 * self.timestep}), got {self.solref[0]}"
            )


@dataclass(frozen=True)
class FingerInfo:
    """Names (after attachment) of one finger's elements in the compiled model.

    ``cap_axis``: for a capsule fingertip (whose surface is the sphere of one cap), the
    capsule's axis towards that cap in the tip-site frame; a contact lies on the cap
    while its point p in that frame has p · cap_axis ≥ 0 (:func:`on_cap`).  None for a
    sphere or a flat pad."""

    name: str
    tip_site: str
    pad_geom: str
    joints: tuple[str, ...]
    actuators: tuple[str, ...]
    tip_shape: str  # "plane" (flat pad) or "sphere"
    tip_radius: float  # sphere radius; 0 for a flat pad
    cap_axis: tuple[float, float, float] | None = None


def on_cap(finger: FingerInfo, point_f: np.ndarray, tol: float = 0.0) -> bool:
    """Whether a contact point (in the tip-site frame F_i) lies on the finger's tip sphere:
    always for a sphere or pad, on the cap's side of the capsule's cap centre otherwise."""
    return finger.cap_axis is None or float(np.dot(point_f, finger.cap_axis)) >= -tol


@dataclass(frozen=True)
class ObjectInfo:
    """The grasped object: a free body with one collision geom."""

    body: str
    geom: str
    shape: str  # "sphere" or "box"
    size: tuple[float, ...]  # (radius,) or box half-sizes (a, b, c)
    mass: float
    initial_position: tuple[float, float, float]


@dataclass
class HandModel:
    """A composed MJCF model plus the names the sensing and control layers need.

    ``initial_ctrl``: actuator setpoints at the initial state (the actuators of joints no
    finger controls hold their joints there); ``servo_compensation``: the Joint Level
    Controller feeds the joint velocity forward through the servo's damping and
    compensates gravity (:mod:`sim.joint_control`), for servos slower than the control
    period; ``palm_normal``: the palm normal in the palm (world) frame."""

    root: mjcf.RootElement
    fingers: tuple[FingerInfo, ...]
    obj: ObjectInfo
    hold_weld: str
    initial_qpos: dict[str, float] = field(default_factory=dict)
    settings: ContactSettings = field(default_factory=ContactSettings)
    initial_ctrl: dict[str, float] = field(default_factory=dict)
    servo_compensation: bool = False
    palm_normal: tuple[float, float, float] = (0.0, 0.0, 1.0)

    def physics(self) -> mjcf.Physics:
        """Compile the model and return a dm_control Physics at the initial state."""
        physics = mjcf.Physics.from_mjcf_model(self.root)
        for joint, value in self.initial_qpos.items():
            physics.named.data.qpos[joint] = value
        for actuator, value in self.initial_ctrl.items():
            physics.named.data.ctrl[actuator] = value
        physics.forward()
        return physics


def joint_limits(hand: HandModel) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Per finger the lower and upper limits of its joints (rad or m), from the model."""
    physics = hand.physics()
    lower, upper = [], []
    for finger in hand.fingers:
        ranges = np.array([physics.named.model.jnt_range[j] for j in finger.joints])
        lower.append(ranges[:, 0])
        upper.append(ranges[:, 1])
    return lower, upper


def apply_settings(root: mjcf.RootElement, settings: ContactSettings) -> None:
    """Set the solver options of ``settings`` on a model's root (an existing hand's too)."""
    root.option.timestep = settings.timestep
    root.option.gravity = (0.0, 0.0, -GRAVITY)
    root.option.cone = settings.cone
    root.option.impratio = settings.impratio
    root.option.noslip_iterations = settings.noslip_iterations
    root.option.noslip_tolerance = settings.noslip_tolerance
    root.option.integrator = "implicitfast"


def new_root(name: str, settings: ContactSettings) -> mjcf.RootElement:
    """An empty scene with ``settings``, radians, a headlight and the floor's material."""
    root = mjcf.RootElement(model=name)
    root.compiler.angle = "radian"
    apply_settings(root, settings)
    add_floor_material(root)
    return root


def add_floor_material(root: mjcf.RootElement) -> None:
    """The headlight and the checker material of the floor."""
    root.visual.headlight.ambient = (0.4, 0.4, 0.4)
    root.visual.headlight.diffuse = (0.6, 0.6, 0.6)
    root.asset.add(
        "texture",
        name="grid",
        type="2d",
        builtin="checker",
        width=256,
        height=256,
        rgb1=(0.85, 0.85, 0.85),
        rgb2=(0.7, 0.7, 0.7),
    )
    root.asset.add("material", name="floor", texture="grid", texrepeat=(8, 8))


def pad_contact(geom, settings: ContactSettings) -> None:
    """Give a fingertip geom the pad's contact settings and collision bits."""
    geom.contype, geom.conaffinity = _PAD_CONTYPE, _PAD_CONAFFINITY
    geom.condim = settings.pad_condim
    geom.friction = (settings.friction, settings.torsional_friction, 0.0)
    geom.solref = settings.solref


def _limited_joint(body, name: str, kind: str, axis, damping: float, armature: float, limit):
    """A limited 1-DOF joint of a finger (``limit``: its symmetric range)."""
    body.add(
        "joint",
        name=name,
        type=kind,
        axis=axis,
        damping=damping,
        armature=armature,
        range=(-limit, limit),
        limited=True,
    )


def _visual_link(body, name: str, fromto, radius: float, mass: float) -> None:
    """A finger link's capsule: mass and looks, no collisions."""
    body.add(
        "geom",
        name=name,
        type="capsule",
        fromto=fromto,
        size=(radius,),
        mass=mass,
        contype=0,
        conaffinity=0,
        rgba=(0.5, 0.5, 0.55, 1),
    )


def add_object(
    root: mjcf.RootElement,
    shape: str,
    size: tuple[float, ...],
    mass: float,
    position: tuple[float, float, float],
    settings: ContactSettings,
    floor_z: float | None = None,
) -> tuple[ObjectInfo, str]:
    """Add the grasped object (a free body, its collision geom and a mark on a ball), the
    acquisition weld ``hold`` (its weld point at the object's centre) and the floor (default
    150 mm below the object)."""
    body = root.worldbody.add("body", name="object", pos=position)
    body.add("freejoint", name="object_free")
    geom_type = "sphere" if shape == "sphere" else "box"
    body.add(
        "geom",
        name="object_geom",
        type=geom_type,
        size=size,
        mass=mass,
        rgba=(0.85, 0.35, 0.2, 1.0),
        contype=_OBJECT_CONTYPE,
        conaffinity=_OBJECT_CONAFFINITY,
        condim=settings.pad_condim,
        friction=(settings.friction, settings.torsional_friction, 0.0),
        solref=settings.solref,
    )
    if geom_type == "sphere":
        # A dot on the ball makes its rolling visible in the video.
        body.add(
            "geom",
            name="object_mark",
            type="sphere",
            size=(0.15 * size[0],),
            pos=(size[0] * 0.9, 0, 0),
            contype=0,
            conaffinity=0,
            mass=0,
            rgba=(0.1, 0.1, 0.8, 1),
        )
    # The weld point at the object's centre (the anchor is in body2's, the world's, frame):
    # at the world origin the weld's soft rotation would couple into its translation over
    # the lever from the origin, so the hold would depend on where the scene's origin lies.
    root.equality.add("weld", name="hold", body1="object", anchor=position)
    floor_z = position[2] - 0.15 if floor_z is None else floor_z
    root.worldbody.add(
        "geom",
        name="floor",
        type="plane",
        size=(0.3, 0.3, 0.01),
        pos=(0, 0, floor_z),
        material="floor",
        contype=_PAD_CONTYPE,
        conaffinity=_PAD_CONAFFINITY,
    )
    info = ObjectInfo(
        body="object",
        geom="object_geom",
        shape=shape,
        size=tuple(size),
        mass=mass,
        initial_position=(float(position[0]), float(position[1]), float(position[2])),
    )
    return info, "hold"


def _look_rotation(z_axis: np.ndarray, x_axis: np.ndarray) -> np.ndarray:
    """Rotation matrix with the given z axis and x axis (x is orthogonalised)."""
    z = z_axis / np.linalg.norm(z_axis)
    x = x_axis - np.dot(x_axis, z) * z
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _quat(rotation: np.ndarray) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rotation).reshape(-1))
    return quat


def _flat_finger(
    name: str,
    tip_rotation: np.ndarray,
    pad_half: float,
    settings: ContactSettings,
    slide_kp: float,
    hinge_kp: float,
) -> mjcf.RootElement:
    """A 6-DOF finger: prismatic x, y, z (palm axes), then revolute joints about the
    fingertip frame's x, y, z axes through the pad centre, then the flat pad."""
    finger = mjcf.RootElement(model=name)
    carriage = finger.worldbody.add("body", name="carriage", gravcomp=1)
    for axis_name, axis in zip("xyz", np.eye(3)):
        _limited_joint(carriage, f"slide_{axis_name}", "slide", axis, 5.0, 0.01, 0.2)
    carriage.add(
        "geom",
        name="carriage",
        type="sphere",
        size=(0.006,),
        mass=0.03,
        contype=0,
        conaffinity=0,
        rgba=(0.4, 0.4, 0.45, 1),
    )
    tip = carriage.add("body", name="fingertip", quat=_quat(tip_rotation), gravcomp=1)
    for axis_name, axis in zip("xyz", np.eye(3)):
        _limited_joint(tip, f"hinge_{axis_name}", "hinge", axis, 0.02, 1e-4, 1.2)
    pad_thickness = 0.003
    pad = tip.add(
        "geom",
        name="pad",
        type="box",
        size=(pad_half, pad_half, pad_thickness),
        pos=(0, 0, -pad_thickness),
        mass=0.02,
        rgba=(0.25, 0.55, 0.85, 1),
    )
    pad_contact(pad, settings)
    _visual_link(tip, "link", (0, 0, -pad_thickness, 0, 0, -0.06), 0.006, 0.01)
    tip.add("site", name="tip", pos=(0, 0, 0), size=(0.002,), rgba=(1, 1, 0, 1))
    for joint in ("slide_x", "slide_y", "slide_z"):
        finger.actuator.add(
            "position",
            name=f"act_{joint}",
            joint=joint,
            kp=slide_kp,
            kv=2 * math.sqrt(slide_kp * 0.06),
            ctrlrange=(-0.2, 0.2),
            ctrllimited=True,
        )
    for joint in ("hinge_x", "hinge_y", "hinge_z"):
        finger.actuator.add(
            "position",
            name=f"act_{joint}",
            joint=joint,
            kp=hinge_kp,
            kv=2 * math.sqrt(hinge_kp * 1.2e-4),
            ctrlrange=(-1.2, 1.2),
            ctrllimited=True,
        )
    return finger


def sphere_point(radius: float, u: float, v: float) -> np.ndarray:
    """The MLS sphere chart c(u, v) = ρ(cos u cos v, −cos u sin v, sin u)."""
    return radius * np.array([math.cos(u) * math.cos(v), -math.cos(u) * math.sin(v), math.sin(u)])


def sphere_gauss_frame(u: float, v: float) -> np.ndarray:
    """Columns x = c_u/|c_u|, y = c_v/|c_v|, z = outward normal of the sphere chart at (u, v)."""
    x = np.array([-math.sin(u) * math.cos(v), math.sin(u) * math.sin(v), math.cos(u)])
    y = np.array([-math.sin(v), -math.cos(v), 0.0])
    return np.column_stack([x, y, np.cross(x, y)])


SECTION5_CONTACTS_DEG = ((8.0, 90.0), (6.0, -90.0))


def two_finger_ball(
    radius: float = 0.04,
    mass: float = 0.1,
    contacts_deg: tuple[tuple[float, float], ...] = SECTION5_CONTACTS_DEG,
    settings: ContactSettings | None = None,
    slide_kp: float = 2000.0,
    hinge_kp: float = 2.0,
    pad_half: float = 0.02,
    ball_height: float = 0.15,
    initial_depth: float = 2e-4,
) -> HandModel:
    """Two 6-DOF fingers with flat pads touching a ball at the given contacts.

    ``contacts_deg`` are the object contact coordinates α_o = (u, v) in degrees in the
    MLS sphere chart (docs/conventions.md); with ψ = 0 and α_f = 0 as in the paper's
    Section 5, the pad of finger i is the tangent plane at c(u_i, v_i) with its x axis
    along c_u (g_{l_o l_f} = R_ψ³ with ψ = 0: x_f = x_o, y_f = −y_o, z_f = −z_o), pressed
    ``initial_depth`` into the ball so that the contact exists from the first step.
    """
    settings = settings or ContactSettings()
    if not radius > 0:
        raise ValueError(f"radius must be positive, got {radius}")
    if not mass > 0:
        raise ValueError(f"mass must be positive, got {mass}")
    if len(contacts_deg) != 2:
        raise ValueError(f"contacts_deg must hold two (u, v) pairs, got {len(contacts_deg)}")
    root = new_root("two_finger_ball", settings)
    centre = np.array([0.0, 0.0, ball_height])
    obj, weld = add_object(root, "sphere", (radius,), mass, tuple(centre), settings)
    fingers = []
    for index, (u_deg, v_deg) in enumerate(contacts_deg, start=1):
        u, v = math.radians(u_deg), math.radians(v_deg)
        gauss = sphere_gauss_frame(u, v)
        tip_rotation = np.column_stack([gauss[:, 0], -gauss[:, 1], -gauss[:, 2]])
        site = root.worldbody.add(
            "site", name=f"mount{index}", pos=centre + sphere_point(radius - initial_depth, u, v)
        )
        name = f"finger{index}"
        site.attach(_flat_finger(name, tip_rotation, pad_half, settings, slide_kp, hinge_kp))
        joints = tuple(
            f"{name}/{j}"
            for j in ("slide_x", "slide_y", "slide_z", "hinge_x", "hinge_y", "hinge_z")
        )
        fingers.append(
            FingerInfo(
                name=name,
                tip_site=f"{name}/tip",
                pad_geom=f"{name}/pad",
                joints=joints,
                actuators=tuple(j.replace("/", "/act_") for j in joints),
                tip_shape="plane",
                tip_radius=0.0,
            )
        )
    return HandModel(root=root, fingers=tuple(fingers), obj=obj, hold_weld=weld, settings=settings)


# Three-fingered hand ---------------------------------------------------------------

THREE_FINGER_AZIMUTHS_DEG = (0.0, 150.0, 210.0)


def _articulated_finger(
    name: str, links: tuple[float, float], tip_radius: float, settings: ContactSettings, kp: float
) -> mjcf.RootElement:
    """A 3R finger hanging from the palm, in its mount frame (x radially outward, z up):
    abduction about x at the base, then flexion about y at the base and at the knuckle,
    links pointing down, a hemispherical fingertip of radius ``tip_radius``."""
    finger = mjcf.RootElement(model=name)
    base = finger.worldbody.add("body", name="proximal", gravcomp=1)
    _limited_joint(base, "abduct", "hinge", (1, 0, 0), 0.05, 2e-4, 0.8)
    _limited_joint(base, "flex1", "hinge", (0, 1, 0), 0.05, 2e-4, 1.5)
    _visual_link(base, "proximal", (0, 0, 0, 0, 0, -links[0]), 0.007, 0.03)
    distal = base.add("body", name="distal", pos=(0, 0, -links[0]), gravcomp=1)
    _limited_joint(distal, "flex2", "hinge", (0, 1, 0), 0.05, 2e-4, 2.5)
    _visual_link(distal, "distal", (0, 0, 0, 0, 0, -links[1]), 0.006, 0.02)
    pad = distal.add(
        "geom",
        name="pad",
        type="sphere",
        size=(tip_radius,),
        pos=(0, 0, -links[1]),
        mass=0.01,
        rgba=(0.25, 0.55, 0.85, 1),
    )
    pad_contact(pad, settings)
    distal.add("site", name="tip", pos=(0, 0, -links[1]), size=(0.002,), rgba=(1, 1, 0, 1))
    for joint in ("abduct", "flex1", "flex2"):
        finger.actuator.add(
            "position",
            name=f"act_{joint}",
            joint=joint,
            kp=kp,
            kv=2 * math.sqrt(kp * 2e-3),
            ctrlrange=(-2.5, 2.5),
            ctrllimited=True,
        )
    return finger


def _planar_two_link_ik(x: float, z: float, l1: float, l2: float) -> tuple[float, float]:
    """Flexion angles (about +y) reaching (x, z) in the x–z plane from the base, links
    pointing down at zero angle, knee bent outward (positive x bulge)."""
    # A rotation θ about +y maps the down vector (0, 0, −1) to (−sin θ, 0, −cos θ).
    d2 = x * x + z * z
    cos_knee = (d2 - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    if abs(cos_knee) > 1:
        raise ValueError("fingertip target out of reach")
    knee = math.acos(cos_knee)
    target_angle = math.atan2(-x, -z)
    offset = math.atan2(l2 * math.sin(knee), l1 + l2 * math.cos(knee))
    return target_angle - offset, knee


def three_finger_hand(
    obj: str = "ball",
    settings: ContactSettings | None = None,
    kp: float = 20.0,
    tip_radius: float = 0.01,
    links: tuple[float, float] = (0.08, 0.07),
    object_height: float = 0.15,
    initial_depth: float = 2e-4,
) -> HandModel:
    """A three-fingered articulated hand holding a ball (radius 35 mm) or a box
    (60 × 50 × 50 mm), both 0.1 kg.  Fingers hang from a palm above the object at the
    azimuths ``THREE_FINGER_AZIMUTHS_DEG`` (a thumb opposing two fingers); at the
    initial state each fingertip touches the object at the height of its centre,
    ``initial_depth`` deep."""
    settings = settings or ContactSettings(pad_condim=3)
    if obj not in ("ball", "box"):
        raise ValueError(f"obj must be 'ball' or 'box', got {obj!r}")
    root = new_root(f"three_finger_{obj}", settings)
    centre = np.array([0.0, 0.0, object_height])
    if obj == "ball":
        info, weld = add_object(root, "sphere", (0.035,), 0.1, tuple(centre), settings)
    else:
        info, weld = add_object(root, "box", (0.03, 0.025, 0.025), 0.1, tuple(centre), settings)
    palm_height = object_height + 0.12
    root.worldbody.add(
        "geom",
        name="palm",
        type="cylinder",
        size=(0.075, 0.008),
        pos=(0, 0, palm_height + 0.01),
        contype=0,
        conaffinity=0,
        rgba=(0.35, 0.35, 0.4, 1),
    )
    fingers, initial = [], {}
    for index, azimuth_deg in enumerate(THREE_FINGER_AZIMUTHS_DEG, start=1):
        azimuth = math.radians(azimuth_deg)
        tip_centre = _tip_centre(
            info, np.array([math.cos(azimuth), math.sin(azimuth), 0.0]), tip_radius - initial_depth
        )
        radial = tip_centre / np.linalg.norm(tip_centre)
        mount_rotation = np.column_stack([radial, np.cross([0, 0, 1.0], radial), [0, 0, 1.0]])
        mount_pos = (
            centre + tip_centre + 0.025 * radial + np.array([0, 0, palm_height - object_height])
        )
        site = root.worldbody.add(
            "site", name=f"mount{index}", pos=mount_pos, quat=_quat(mount_rotation)
        )
        name = f"finger{index}"
        site.attach(_articulated_finger(name, links, tip_radius, settings, kp))
        flex1, flex2 = _planar_two_link_ik(-0.025, object_height - palm_height, *links)
        initial.update({f"{name}/abduct": 0.0, f"{name}/flex1": flex1, f"{name}/flex2": flex2})
        joints = tuple(f"{name}/{j}" for j in ("abduct", "flex1", "flex2"))
        fingers.append(
            FingerInfo(
                name=name,
                tip_site=f"{name}/tip",
                pad_geom=f"{name}/pad",
                joints=joints,
                actuators=tuple(j.replace("/", "/act_") for j in joints),
                tip_shape="sphere",
                tip_radius=tip_radius,
            )
        )
    return HandModel(
        root=root,
        fingers=tuple(fingers),
        obj=info,
        hold_weld=weld,
        initial_qpos=initial,
        settings=settings,
    )


def _tip_centre(info: ObjectInfo, direction: np.ndarray, tip_radius: float) -> np.ndarray:
    """Horizontal offset from the object centre of a fingertip sphere touching the
    object where the ray along ``direction`` leaves it (a box face is touched along
    its normal)."""
    if info.shape == "sphere":
        return (info.size[0] + tip_radius) * direction
    a, b = info.size[0], info.size[1]
    tx = a / abs(direction[0]) if abs(direction[0]) > 1e-12 else math.inf
    ty = b / abs(direction[1]) if abs(direction[1]) > 1e-12 else math.inf
    point = min(tx, ty) * direction
    normal = (
        np.array([math.copysign(1.0, direction[0]), 0, 0])
        if tx < ty
        else np.array([0, math.copysign(1.0, direction[1]), 0])
    )
    return point + tip_radius * normal
