"""Load a user's MJCF hand with a hand spec into a :class:`sim.models.HandModel`.

:func:`load_hand` takes the hand as an MJCF file or a ``dm_control.mjcf`` element and a
spec (:mod:`sim.hands.spec`), and builds the scene (docs/hands.md): the MJCF cleaned
(:mod:`sim.hands.mjcf_clean`), the contact settings of :class:`sim.models.ContactSettings`
applied to its root and its fingertip geoms, the ball, the floor and the acquisition
weld added, the grasp placed (:mod:`sim.hands.placement`) and a tip site added on each
grasping finger.  The fingertip surface comes from the tip geom: a sphere is a sphere, a
capsule the sphere of its cap farther from the finger's base, a box the face towards the
object as a plane.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
from dm_control import mjcf

from sim.hands.approach import Approach, LoadedHand, path
from sim.hands.defaults import GRASPS, OBJECT_MASS, OBJECT_RADIUS, PAD_CONDIM, PRESETS
from sim.hands.mjcf_clean import clean_mjcf
from sim.hands.placement import FingerIK, TipGeometry, check_clearance, place_finger
from sim.hands.spec import FingerSpec, HandSpec, read_spec
from sim.models import (
    ContactSettings,
    FingerInfo,
    HandModel,
    add_floor_material,
    add_object,
    apply_settings,
    pad_contact,
)

_RESERVED = {
    "body": ("object",),
    "geom": ("object_geom", "object_mark", "floor"),
    "equality": ("hold",),
    "material": ("floor",),
    "texture": ("grid",),
}
_HINGE_SLIDE = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
_GEOM_KINDS = {
    mujoco.mjtGeom.mjGEOM_SPHERE: "sphere",
    mujoco.mjtGeom.mjGEOM_CAPSULE: "capsule",
    mujoco.mjtGeom.mjGEOM_BOX: "box",
}


def _source(hand: str | Path | mjcf.RootElement) -> tuple[str, Path, dict[str, bytes] | None]:
    if isinstance(hand, mjcf.RootElement):
        return hand.to_xml_string(), Path("."), hand.get_assets()
    path = Path(hand)
    try:
        return path.read_text(), path.parent, None
    except OSError as exc:
        raise ValueError(f"hand MJCF {path}: {exc.strerror or exc}") from None


def _mount_rotation(spec: HandSpec) -> np.ndarray:
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(spec.mount_quat, dtype=float))
    return R.reshape(3, 3)


def _finger_elements(root: mjcf.RootElement, finger: FingerSpec):
    """(joints, actuators, tip geom or body) of ``finger``, a ValueError naming what is missing."""
    joints = []
    for name in finger.joints:
        joint = root.find("joint", name)
        if joint is None:
            raise ValueError(f"finger {finger.name}: joint {name!r} not found in the MJCF model")
        joints.append(joint)
    if finger.actuators is not None:
        actuators = []
        for name in finger.actuators:
            actuator = root.find("actuator", name)
            if actuator is None:
                raise ValueError(
                    f"finger {finger.name}: actuator {name!r} not found in the MJCF model"
                )
            actuators.append(actuator)
    else:
        by_joint: dict[str, object] = {}
        for actuator in root.find_all("actuator"):
            if actuator.tag == "position" and actuator.joint is not None:
                target = actuator.joint if isinstance(actuator.joint, str) else actuator.joint.name
                by_joint.setdefault(target, actuator)
        missing = [j for j in finger.joints if j not in by_joint]
        if missing:
            raise ValueError(
                f"finger {finger.name}: no position actuator on joint {missing[0]!r}; "
                "name the actuators in the spec"
            )
        actuators = [by_joint[j] for j in finger.joints]
    tip = root.find("geom", finger.tip) or root.find("body", finger.tip)
    if tip is None:
        raise ValueError(
            f"finger {finger.name}: tip {finger.tip!r} is neither a geom nor a body of the MJCF model"
        )
    return joints, actuators, tip


def _tip_geom(physics: mjcf.Physics, finger: FingerSpec, tip):
    """The tip's collision geom element: the geom itself, or the body's one collision geom."""
    if tip.tag == "geom":
        return tip
    colliding = [
        g
        for g in tip.find_all("geom", immediate_children_only=True)
        if physics.bind(g).contype or physics.bind(g).conaffinity
    ]
    if len(colliding) != 1:
        raise ValueError(
            f"finger {finger.name}: tip body {finger.tip!r} has {len(colliding)} collision geoms; "
            "name the tip geom instead"
        )
    return colliding[0]


def _tip_geometry(
    model: mujoco.MjModel, data: mujoco.MjData, finger: FingerSpec, geom: int, first_joint: int
) -> TipGeometry:
    kind = _GEOM_KINDS.get(int(model.geom_type[geom]))
    if kind is None:
        raise ValueError(
            f"finger {finger.name}: tip geom is a {mujoco.mjtGeom(model.geom_type[geom]).name}; "
            "a fingertip must be a sphere, capsule or box"
        )
    surface = "plane" if kind == "box" else "sphere"
    if finger.surface is not None and finger.surface != surface:
        raise ValueError(
            f"finger {finger.name}: surface {finger.surface!r} does not match its {kind} tip geom "
            f"(a {kind} gives {surface!r})"
        )
    body = int(model.geom_bodyid[geom])
    pos = model.geom_pos[geom].copy()
    flat = np.zeros(9)
    mujoco.mju_quat2Mat(flat, model.geom_quat[geom])
    rot = flat.reshape(3, 3)
    size = model.geom_size[geom]
    if kind == "sphere":
        return TipGeometry(body, geom, kind, float(size[0]), pos)
    if kind == "box":
        return TipGeometry(body, geom, kind, 0.0, pos, rotation=rot, half=size.copy())
    # The cap farther from the finger's first joint: the end of the finger.
    axis = rot[:, 2]
    R_body, x_body = data.xmat[body].reshape(3, 3), data.xpos[body]
    ends = [pos + s * size[1] * axis for s in (1.0, -1.0)]
    base = data.xanchor[first_joint]
    far = int(np.argmax([np.linalg.norm(x_body + R_body @ e - base) for e in ends]))
    return TipGeometry(body, geom, kind, float(size[0]), ends[far], axis=(1.0, -1.0)[far] * axis)


def _owner(model: mujoco.MjModel, fingers: list[tuple[str, list[int]]]):
    """geom → the finger whose joints move it (or its body's name)."""

    def name(geom: int) -> str:
        body = int(model.geom_bodyid[geom])
        for finger, joints in fingers:
            chain = body
            while chain > 0:
                if any(model.jnt_bodyid[j] == chain for j in joints):
                    return f"finger {finger}"
                chain = int(model.body_parentid[chain])
        return f"body {model.body(body).name or body}"

    return name


def _directions(tips, centre: np.ndarray, normal: np.ndarray, iks, grasp: str) -> list[np.ndarray]:
    """Preset contact directions d (into the ball) about the palm normal.  With every
    finger at mid-range joint values, the thumb's contact, on the equator, faces away from
    the other fingertips' centroid (the thumb opposes the fingers); the other fingers' are
    spread opposite it (:data:`sim.hands.defaults.PRESETS`: azimuth, elevation) in the
    order of their fingertips' azimuths about the ball."""
    points = []
    for tip, ik in zip(tips, iks):
        x, R = ik._frame(0.5 * (ik.lower + ik.upper))
        points.append(x + R @ tip.centre)

    def flat(v: np.ndarray) -> np.ndarray:
        v = v - (v @ normal) * normal
        if np.linalg.norm(v) < 1e-9:
            raise ValueError("the fingertips line up along the palm normal: give the contacts")
        return v / np.linalg.norm(v)

    e1 = flat(centre - np.mean(points[1:], axis=0))
    e2 = np.cross(normal, e1)
    azimuth = [
        math.atan2(flat(p - centre) @ e2, flat(p - centre) @ e1) % (2 * math.pi) for p in points[1:]
    ]
    order = np.argsort(azimuth)
    contacts = [(0.0, 0.0)] * len(azimuth)
    for rank, preset in zip(order, PRESETS[grasp]):
        contacts[rank] = preset
    directions = [-e1]
    for a_deg, e_deg in contacts:
        a, e = math.pi + math.radians(a_deg), math.radians(e_deg)
        # d points into the ball: the contact at elevation e is at −d, above the equator.
        directions.append(
            -(math.cos(e) * (math.cos(a) * e1 + math.sin(a) * e2) + math.sin(e) * normal)
        )
    return directions


def load_hand(
    spec: HandSpec | str | Path,
    hand: str | Path | mjcf.RootElement | None = None,
    *,
    grasp: str = "tripod",
    contacts: dict[str, tuple[float, float, float]] | None = None,
    object_radius: float = OBJECT_RADIUS,
    object_mass: float = OBJECT_MASS,
    object_position: tuple[float, float, float] | None = None,
    settings: ContactSettings | None = None,
    approach: Approach | None = None,
) -> LoadedHand:
    """The hand of ``spec`` (a :class:`HandSpec` or a spec file) holding a ball.

    ``hand``: the MJCF file or element (default: the spec's ``mjcf``).  ``grasp``: a preset
    of :data:`GRASPS` (the spec's first 2, 3 or 4 fingers), or with ``contacts`` (finger
    name → contact point on the ball, world frame) those fingers.  ``object_position``:
    the ball's centre in the world (default: the spec's for the grasp, else the centroid
    of the grasping fingertips at their mid-range joint values).  ``approach``: the
    pre-shape's stand-off and the approach time (default: the spec's).
    """
    settings = settings or ContactSettings(
        pad_condim=PAD_CONDIM.get(grasp, 3) if contacts is None else 3
    )
    if not isinstance(spec, HandSpec):
        spec = read_spec(spec)
    approach = approach or Approach(spec.approach_standoff, spec.approach_duration)
    hand = hand if hand is not None else spec.mjcf
    if hand is None:
        raise ValueError("mjcf: no hand given (neither the spec's mjcf nor a hand file)")
    if not (math.isfinite(object_radius) and object_radius > 0):
        raise ValueError(f"object_radius must be positive, got {object_radius}")
    if not (math.isfinite(object_mass) and object_mass > 0):
        raise ValueError(f"object_mass must be positive, got {object_mass}")
    if contacts is not None:
        unknown = set(contacts) - {f.name for f in spec.fingers}
        if unknown:
            raise ValueError(f"contacts: no finger {min(unknown)!r} in the spec")
        grasping = [f for f in spec.fingers if f.name in contacts]
    else:
        if grasp not in GRASPS:
            raise ValueError(f"grasp must be one of {tuple(GRASPS)}, got {grasp!r}")
        if len(spec.fingers) < GRASPS[grasp]:
            raise ValueError(
                f"grasp {grasp!r} needs {GRASPS[grasp]} fingers, the spec has {len(spec.fingers)}"
            )
        grasping = list(spec.fingers[: GRASPS[grasp]])
    spec_position = spec.position_for(None if contacts is not None else grasp)

    xml, model_dir, assets = _source(hand)
    root = mjcf.from_xml_string(
        clean_mjcf(xml, model_dir, assets, spec.mount_pos, spec.mount_quat),
        model_dir=str(model_dir),
        assets=assets,
    )
    for tag, names in _RESERVED.items():
        for name in names:
            if root.find(tag, name) is not None:
                raise ValueError(
                    f"the MJCF model already has a {tag} named {name!r}, which the scene adds"
                )
    elements = {f.name: _finger_elements(root, f) for f in spec.fingers}
    for actuators in (a for _, a, _ in elements.values()):
        for actuator in actuators:
            if actuator.gear is not None and not np.allclose(actuator.gear[:1], 1.0):
                raise ValueError(
                    f"actuator {actuator.name}: gear must be 1 (the servo acts on the joint angle)"
                )
    apply_settings(root, settings)
    add_floor_material(root)
    physics = mjcf.Physics.from_mjcf_model(root)
    if spec.armature is not None:
        # The reflected inertia of geared servos: without it, links of a few grams make the
        # fingertip contacts chatter at a 1 ms step (docs/hands.md).
        for joints, _, _ in elements.values():
            for joint in joints:
                if physics.bind(joint).armature < spec.armature:
                    joint.armature = spec.armature
        physics = mjcf.Physics.from_mjcf_model(root)
    model, data = physics.model.ptr, physics.data.ptr
    tip_elements, tips = [], []
    for finger in grasping:
        joints, _, tip = elements[finger.name]
        geom = _tip_geom(physics, finger, tip)
        tip_elements.append(geom)
        tips.append(
            _tip_geometry(
                model,
                data,
                finger,
                int(physics.bind(geom).element_id),
                int(physics.bind(joints[0]).element_id),
            )
        )

    R_mount, p_mount = _mount_rotation(spec), np.asarray(spec.mount_pos)
    normal = R_mount @ (np.asarray(spec.palm_normal) / np.linalg.norm(spec.palm_normal))
    qpos0 = np.clip(data.qpos.copy(), *_qpos_limits(model))
    joint_ids = [[int(physics.bind(j).element_id) for j in elements[f.name][0]] for f in grasping]
    iks = [FingerIK(model, qpos0, j, t) for j, t in zip(joint_ids, tips)]
    if object_position is not None:
        centre = np.asarray(object_position, dtype=float)
    elif spec_position is not None:
        centre = p_mount + R_mount @ np.asarray(spec_position)
    else:
        centre = np.mean([ik._frame(0.5 * (ik.lower + ik.upper))[0] for ik in iks], axis=0)
    if contacts is not None:
        directions = []
        for finger in grasping:
            offset = centre - np.asarray(contacts[finger.name], dtype=float)
            if abs(np.linalg.norm(offset) - object_radius) > 1e-3:
                raise ValueError(
                    f"contacts.{finger.name}: the point is {1000 * np.linalg.norm(offset):.1f} mm from "
                    f"the ball's centre, not on its surface ({1000 * object_radius:g} mm)"
                )
            directions.append(offset / np.linalg.norm(offset))
    else:
        directions = _directions(tips, centre, normal, iks, grasp)
    placements = [
        place_finger(ik, f.name, centre, object_radius, d, approach.standoff)
        for ik, f, d in zip(iks, grasping, directions)
    ]

    lowest = float(np.min(data.geom_xpos[:, 2] - model.geom_rbound)) if model.ngeom else centre[2]
    obj, weld = add_object(
        root,
        "sphere",
        (object_radius,),
        object_mass,
        tuple(centre),
        settings,
        floor_z=min(centre[2] - 0.15, lowest - 0.01),
    )
    fingers = []
    for finger, geom, tip, placement in zip(grasping, tip_elements, tips, placements):
        joints, actuators, _ = elements[finger.name]
        if geom.name is None:
            geom.name = f"cosam_{finger.name}_tip"
        pad_contact(geom, settings)
        site_name = finger.tip_site or f"cosam_{finger.name}_tip_site"
        site = root.find("site", site_name) if finger.tip_site else None
        if finger.tip_site and site is None:
            raise ValueError(
                f"finger {finger.name}: tip_site {finger.tip_site!r} not found in the MJCF model"
            )
        if site is None:
            body = geom.parent
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(quat, np.ascontiguousarray(placement.site_rotation).reshape(-1))
            body.add(
                "site",
                name=site_name,
                pos=placement.site_pos,
                quat=quat,
                size=(0.002,),
                rgba=(1, 1, 0, 1),
            )
        cap_axis = None if tip.axis is None else tuple(placement.site_rotation.T @ tip.axis)
        fingers.append(
            FingerInfo(
                name=finger.name,
                tip_site=site_name,
                pad_geom=geom.name,
                joints=tuple(j.name for j in joints),
                actuators=tuple(a.name for a in actuators),
                tip_shape="plane" if tip.kind == "box" else "sphere",
                tip_radius=tip.radius,
                cap_axis=cap_axis,
            )
        )
    initial: dict[str, float] = {}
    pressed: dict[str, float] = {}
    preshape: dict[str, float] = {}
    for placement, info in zip(placements, fingers):
        initial.update(dict(zip(info.joints, placement.theta.tolist())))
        pressed.update(dict(zip(info.actuators, placement.pressed.tolist())))
        preshape.update(dict(zip(info.joints, placement.preshape.tolist())))
    hand_model = LoadedHand(
        root=root,
        fingers=tuple(fingers),
        obj=obj,
        hold_weld=weld,
        settings=settings,
        servo_compensation=True,
        palm_normal=tuple(normal),
        approach=approach,
        preshape=preshape,
    )
    hand_model.initial_qpos = _all_joints(root, qpos0, model, initial)
    scene = hand_model.physics()
    model, data = scene.model.ptr, scene.data.ptr
    hand_model.initial_ctrl = {
        model.actuator(a).name: float(data.qpos[model.jnt_qposadr[model.actuator_trnid[a, 0]]])
        for a in range(model.nu)
        if model.actuator(a).name
        and model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT
        and model.actuator_biastype[a] != 0
    }
    hand_model.initial_ctrl.update(pressed)
    _check_placed(scene, hand_model)
    _check_preshape(scene, hand_model, placements)
    return hand_model


def _qpos_limits(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """Per qpos entry the joint limits (−∞, ∞ for unlimited joints and free/ball joints)."""
    lower, upper = np.full(model.nq, -np.inf), np.full(model.nq, np.inf)
    for j in range(model.njnt):
        if model.jnt_limited[j] and int(model.jnt_type[j]) in _HINGE_SLIDE:
            adr = model.jnt_qposadr[j]
            lower[adr], upper[adr] = model.jnt_range[j]
    return lower, upper


def _all_joints(
    root: mjcf.RootElement, qpos0: np.ndarray, model: mujoco.MjModel, placed: dict[str, float]
) -> dict[str, float]:
    """Initial values of every hinge and slide joint: placed, else qpos0 within limits."""
    out = {}
    for j in range(model.njnt):
        name = model.joint(j).name
        if name and int(model.jnt_type[j]) in _HINGE_SLIDE:
            out[name] = placed.get(name, float(qpos0[model.jnt_qposadr[j]]))
    return out


def _check_placed(scene: mjcf.Physics, hand: HandModel) -> None:
    """Every geom but the fingertips clear of the object at the initial state."""
    model, data = scene.model.ptr, scene.data.ptr
    obj_geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, hand.obj.geom)
    pads = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f.pad_geom) for f in hand.fingers}
    names = [
        (f.name, [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in f.joints])
        for f in hand.fingers
    ]
    owner = _owner(model, names)
    check_clearance(model, data, obj_geom, pads, owner, "placed grasp")
    for contact in data.contact[: data.ncon]:
        pair = {int(contact.geom1), int(contact.geom2)}
        if obj_geom in pair and pair & pads:
            continue
        a, b = sorted(pair)
        raise ValueError(
            f"{owner(a)} and {owner(b)} would collide at the placed grasp; choose other contacts"
        )


#: Points of the approach path, besides its ends, where the links are checked clear.
_PATH_SAMPLES = 8


def _check_preshape(scene: mjcf.Physics, hand: LoadedHand, placements) -> None:
    """At the pre-shape every geom of the hand, the fingertips included, clear of the
    object and no two geoms in contact; along the approach path every geom but the
    fingertips clear of the object."""
    model, data = scene.model.ptr, scene.data.ptr
    obj_geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, hand.obj.geom)
    pads = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f.pad_geom) for f in hand.fingers}
    owner = _owner(
        model,
        [
            (f.name, [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in f.joints])
            for f in hand.fingers
        ],
    )
    adr = [
        model.jnt_qposadr[
            [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in f.joints]
        ]
        for f in hand.fingers
    ]
    for k in range(_PATH_SAMPLES + 1):
        for a, placement in zip(adr, placements):
            data.qpos[a] = path(placement.preshape, placement.theta, k / (_PATH_SAMPLES + 1))
        mujoco.mj_forward(model, data)
        if k == 0:
            check_clearance(model, data, obj_geom, set(), owner, "pre-shape")
            for contact in data.contact[: data.ncon]:
                a, b = sorted((int(contact.geom1), int(contact.geom2)))
                raise ValueError(
                    f"{owner(a)} and {owner(b)} would collide at the pre-shape; choose a smaller "
                    "approach.standoff or other contacts"
                )
        else:
            check_clearance(model, data, obj_geom, pads, owner, "approach")
