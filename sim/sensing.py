"""The hand's sensors, read from MuJoCo as a real hand would measure them.

Per finger (Section 1 of the paper: "tactile, force/torque and vision sensors"):

* **tactile**: where the fingertip touches and the contact normal — the
  normal-force-weighted centre of MuJoCo's contacts between the fingertip pad and the
  object, and their normal;
* **force**: the wrench the finger applies to the object, from ``mj_contactForce``;
* **joint encoders** θ_i, the fingertip pose g_pf (forward kinematics) and the body
  Jacobian of the fingertip frame;
* **vision**: the object pose g_po.

MuJoCo's sign and ordering conventions (docs/simulation.md, "Sensing"; checked by
tests/sim/test_sim_sensing.py): ``contact.frame`` holds the axes as rows,
row 0 the normal, pointing from ``contact.geom[0]`` to ``contact.geom[1]``;
``mj_contactForce`` returns, in that frame, the wrench geom[0] exerts on geom[1]; the
geoms are ordered by geom type, not by the order written in the model.  So the force
the finger applies to the object is ``+frameᵀ f`` when the object is geom[1] and
``−frameᵀ f`` when it is geom[0].

The readings are converted into what the CoSAM² pipeline consumes
(:class:`motion.types.FingerSensing`): the tactile contact point and inward normal in
the object frame O, from which :func:`motion.pipeline.sensed_contacts` derives the
contact coordinates η_i = (α_f, α_o, ψ) (Section 2), and the measured fingertip wrench
F_i^m of eq. (22), in the fingertip frame F_i with the moment about its origin.  Optional Gaussian noise and a latency of
whole control ticks model imperfect sensors.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass, replace

import mujoco
import numpy as np

from motion.rigid import cross, pose
from motion.surfaces import Plane, Sphere, Surface
from motion.types import FingerSensing, SensedState
from sim.models import HandModel


@dataclass(frozen=True)
class SensorNoise:
    """Standard deviations of zero-mean Gaussian sensor noise (0 = ideal sensor).

    position: tactile contact location (m); normal: tactile normal direction (rad);
    force: each component of the measured contact force (N); object_position: vision
    (m); seed: the random generator's seed.
    """

    position: float = 0.0
    normal: float = 0.0
    force: float = 0.0
    object_position: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("position", "normal", "force", "object_position"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"noise {name} must be a non-negative number, got {value}")

    @property
    def active(self) -> bool:
        return any(getattr(self, n) > 0 for n in ("position", "normal", "force", "object_position"))


@dataclass(frozen=True)
class ContactReading:
    """One finger's contact with the object, in palm (world) coordinates.

    ``point``: tactile contact location; ``normal``: unit **inward** object normal (the
    direction the finger pushes); ``force``/``torque``: the wrench the finger applies to
    the object, moment about ``point``.  ``active`` is False when the finger does not
    touch the object (the other fields are then zero).
    """

    active: bool
    point: np.ndarray
    normal: np.ndarray
    force: np.ndarray
    torque: np.ndarray

    @property
    def normal_force(self) -> float:
        return float(self.force @ self.normal) if self.active else 0.0

    @property
    def tangential_force(self) -> float:
        return (
            float(np.linalg.norm(self.force - (self.force @ self.normal) * self.normal))
            if self.active
            else 0.0
        )


@dataclass(frozen=True)
class FingerReading:
    """Everything sensed of one finger at one instant (palm coordinates)."""

    theta: np.ndarray
    g_pf: np.ndarray
    jacobian: np.ndarray
    contact: ContactReading


@dataclass(frozen=True)
class HandReading:
    """A snapshot of all sensors: simulation time, object pose g_po and the fingers."""

    time: float
    g_po: np.ndarray
    fingers: tuple[FingerReading, ...]


def _no_contact() -> ContactReading:
    z = np.zeros(3)
    return ContactReading(False, z, z, z, z)


def read_contact(
    model: mujoco.MjModel, data: mujoco.MjData, pad_geom: int, object_geom: int
) -> ContactReading:
    """Aggregate MuJoCo's active contacts between ``pad_geom`` and ``object_geom``.

    The location is the normal-force-weighted centre of the contact points (a tactile
    array's centre of pressure); the normal is the force-weighted mean normal; the
    moment of the total wrench is taken about that centre.
    """
    points, normals, forces, torques, weights = [], [], [], [], []
    f6 = np.zeros(6)
    # The contact list's fields as arrays (one row per contact): the pair's contacts found
    # at once, not by reading every contact of the scene.
    contacts = data.contact
    geom = contacts.geom
    pair = ((geom[:, 0] == pad_geom) & (geom[:, 1] == object_geom)) | (
        (geom[:, 0] == object_geom) & (geom[:, 1] == pad_geom)
    )
    found = np.flatnonzero(pair & (contacts.efc_address >= 0))
    frames, positions, second = contacts.frame, contacts.pos, geom[:, 1]
    for i in found.tolist():
        mujoco.mj_contactForce(model, data, i, f6)
        frame = frames[i].reshape(3, 3)  # rows: normal, tangent 1, tangent 2
        sign = 1.0 if second[i] == object_geom else -1.0  # force on geom[1] is +frameᵀ f
        force = sign * frame.T @ f6[:3]
        torque = sign * frame.T @ f6[3:]
        inward = sign * frame[0]  # from the finger into the object
        points.append(positions[i].copy())
        normals.append(inward)
        forces.append(force)
        torques.append(torque)
        weights.append(max(float(f6[0]), 0.0))
    if not points:
        return _no_contact()
    weight = np.asarray(weights)
    w = weight / weight.sum() if weight.sum() > 0 else np.full(len(points), 1.0 / len(points))
    centre = np.einsum("i,ij->j", w, np.asarray(points))
    normal = np.einsum("i,ij->j", w, np.asarray(normals))
    normal /= np.linalg.norm(normal)
    force = np.sum(forces, axis=0)
    torque = np.sum([t + cross(p - centre, f) for p, f, t in zip(points, forces, torques)], axis=0)
    return ContactReading(True, centre, normal, force, torque)


def object_surface(hand: HandModel) -> Surface:
    """The object's surface as a chart in the object frame O (a ball: MLS sphere chart)."""
    if hand.obj.shape != "sphere":
        raise ValueError(f"no chart for object shape {hand.obj.shape!r}; only 'sphere' has one")
    return Sphere(hand.obj.size[0])


def fingertip_surface(shape: str, radius: float) -> Surface:
    """The fingertip surface in F_i: the pad plane z = 0 or the tip sphere."""
    return Plane() if shape == "plane" else Sphere(radius)


def fingertip_wrench(reading: ContactReading, g_pf: np.ndarray) -> np.ndarray:
    """F_i^m: the finger's wrench on the object in F_i, moment about F_i's origin."""
    R, p = g_pf[:3, :3], g_pf[:3, 3]
    moment = cross(reading.point - p, reading.force) + reading.torque
    return np.concatenate([R.T @ reading.force, R.T @ moment])


class HandSensors:
    """Reads a :class:`HandModel`'s sensors from a dm_control Physics.

    ``read()`` gives the true snapshot; ``sensed_reading()`` what the controller sees:
    the snapshot from ``latency`` calls earlier, with noise, which ``to_sensed_state``
    converts into a :class:`motion.types.SensedState`.
    """

    def __init__(
        self, physics, hand: HandModel, noise: SensorNoise | None = None, latency: int = 0
    ):
        if latency < 0:
            raise ValueError(
                f"latency must be a non-negative number of control ticks, got {latency}"
            )
        self.model, self.data = physics.model.ptr, physics.data.ptr
        self.hand = hand
        self.noise = noise or SensorNoise()
        self._rng = np.random.default_rng(self.noise.seed)
        self._buffer: collections.deque[HandReading] = collections.deque(maxlen=latency + 1)
        name2id = mujoco.mj_name2id
        self.object_body = name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, hand.obj.body)
        self.object_geom = name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, hand.obj.geom)
        self._fingers = []
        for finger in hand.fingers:
            site = name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, finger.tip_site)
            pad = name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, finger.pad_geom)
            joints = [name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in finger.joints]
            qadr = np.array([self.model.jnt_qposadr[j] for j in joints])
            dadr = np.array([self.model.jnt_dofadr[j] for j in joints])
            self._fingers.append((site, pad, qadr, dadr))
        self._qpos: np.ndarray | None = None
        self._time: float | None = None
        self._jacp = np.zeros((3, self.model.nv))
        self._jacr = np.zeros((3, self.model.nv))

    def set_state(self, qpos: np.ndarray | None, time: float | None) -> None:
        """Read joint positions from ``qpos`` and report ``time`` instead of ``data.qpos``
        and ``data.time`` (the harness passes the state whose kinematics and contact
        forces ``data`` holds after ``mj_step``); None returns to ``data``'s own."""
        self._qpos, self._time = qpos, time

    def objectpose(self) -> np.ndarray:
        return pose(
            self.data.xmat[self.object_body].reshape(3, 3), self.data.xpos[self.object_body]
        )

    def read(self) -> HandReading:
        """The true (noise-free, latency-free) sensor snapshot of the current state."""
        fingers = []
        qpos = self.data.qpos if self._qpos is None else self._qpos
        for site, pad, qadr, dadr in self._fingers:
            R = self.data.site_xmat[site].reshape(3, 3).copy()
            g_pf = pose(R, self.data.site_xpos[site])
            mujoco.mj_jacSite(self.model, self.data, self._jacp, self._jacr, site)
            # Body Jacobian of F_i: V^b = (Rᵀ ṗ, Rᵀ ω) (MLS §2.4, docs/conventions.md).
            jacobian = np.vstack([R.T @ self._jacp[:, dadr], R.T @ self._jacr[:, dadr]])
            contact = read_contact(self.model, self.data, pad, self.object_geom)
            fingers.append(FingerReading(qpos[qadr].copy(), g_pf, jacobian, contact))
        time = float(self.data.time) if self._time is None else self._time
        return HandReading(time, self.objectpose(), tuple(fingers))

    def _noisy(self, reading: HandReading) -> HandReading:
        noise, rng = self.noise, self._rng
        g_po = reading.g_po.copy()
        g_po[:3, 3] += rng.normal(0.0, noise.object_position, 3) if noise.object_position else 0.0
        fingers = []
        for finger in reading.fingers:
            c = finger.contact
            if c.active:
                normal = c.normal + (rng.normal(0.0, noise.normal, 3) if noise.normal else 0.0)
                normal = normal / np.linalg.norm(normal)
                c = replace(
                    c,
                    point=c.point + (rng.normal(0.0, noise.position, 3) if noise.position else 0.0),
                    normal=normal,
                    force=c.force + (rng.normal(0.0, noise.force, 3) if noise.force else 0.0),
                )
            fingers.append(replace(finger, contact=c))
        return replace(reading, g_po=g_po, fingers=tuple(fingers))

    def sensed_reading(self) -> HandReading:
        """The snapshot the controller sees this tick (delayed by ``latency`` ticks, noisy)."""
        self._buffer.append(self.read())
        reading = self._buffer[0]
        return self._noisy(reading) if self.noise.active else reading

    @property
    def latest(self) -> HandReading:
        """The true snapshot the last :meth:`sensed_reading` took (no second read of the
        unchanged state)."""
        return self._buffer[-1]

    def to_sensed_state(self, reading: HandReading) -> SensedState:
        """Convert a snapshot into the pipeline's :class:`SensedState` (tactile contact
        in O, from which the pipeline derives η_i, and F_i^m).

        A finger out of contact has no tactile reading, so the conversion raises
        :class:`LostContact` (the loop records it as a drop).
        """
        fingers = []
        R_po, p_po = reading.g_po[:3, :3], reading.g_po[:3, 3]
        for i, finger in enumerate(reading.fingers):
            c = finger.contact
            if not c.active:
                raise LostContact(i + 1)
            fingers.append(
                FingerSensing(
                    theta=finger.theta,
                    g_pf=finger.g_pf,
                    jacobian=finger.jacobian,
                    eta=None,
                    contact_point=R_po.T @ (c.point - p_po),
                    contact_normal=R_po.T @ c.normal,
                    wrench=fingertip_wrench(c, finger.g_pf),
                )
            )
        return SensedState(time=reading.time, g_po=reading.g_po, fingers=fingers)


class LostContact(RuntimeError):
    """Finger ``finger`` (1-based) no longer touches the object."""

    def __init__(self, finger: int):
        super().__init__(f"finger {finger} lost contact with the object")
        self.finger = finger
