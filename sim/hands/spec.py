"""The hand spec: which joints, actuators and tip make each finger of an MJCF hand.

A TOML file (docs/hands.md)::

    mjcf = "right_hand.xml"          # relative to this file
    mount = {pos = [0, 0, 0], quat = [1, 0, 0, 0]}   # optional: where the hand is put
    palm_normal = [0, 0, 1]          # optional: the palm normal, in the MJCF file's world frame
    object_position = [0.1, 0, 0.06] # optional: the object centre, in the MJCF file's world frame,
                                     # or per grasp preset: {tripod = [...], four = [...]}
    armature = 0.001                 # optional: least joint armature (kg·m²) of the fingers
    approach = {standoff = 0.015, duration = 0.4}   # optional: pre-shape stand-off (m), approach time (s)

    [[finger]]                       # thumb first: the grasp presets take the first fingers
    name = "thumb"
    joints = ["thj0", "thj1", "thj2", "thj3"]   # base to tip
    tip = "th_tip"        # a geom, or a body whose one collision geom it is
    # optional: actuators = [...], tip_site = "...", surface = "sphere" | "plane"
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

from sim.hands.defaults import APPROACH_S, STANDOFF

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

SURFACES = ("sphere", "plane")
_FINGER_KEYS = {"name", "joints", "tip", "actuators", "tip_site", "surface"}
_TOP_KEYS = {"mjcf", "mount", "palm_normal", "object_position", "armature", "approach", "finger"}


@dataclass(frozen=True)
class FingerSpec:
    """One finger: joint names base to tip, the tip geom or body, optional actuator names
    (default: the position actuators on the joints), tip site and surface override."""

    name: str
    joints: tuple[str, ...]
    tip: str
    actuators: tuple[str, ...] | None = None
    tip_site: str | None = None
    surface: str | None = None


@dataclass(frozen=True)
class HandSpec:
    """A hand spec: the MJCF file (None when given separately), the fingers (thumb first),
    the mount pose (position m, quaternion w x y z) and the palm normal and an optional
    object centre, both in the MJCF file's world frame (the mount moves them with the hand)."""

    mjcf: Path | None
    fingers: tuple[FingerSpec, ...]
    mount_pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mount_quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    palm_normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    object_position: tuple[float, float, float] | None = None
    object_positions: dict[str, tuple[float, ...]] = field(default_factory=dict)
    #: Least armature (reflected motor inertia, kg·m² or kg) of every finger joint; None:
    #: the model's own.
    armature: float | None = None
    #: The pre-shape's fingertips this far (m) off their contacts along the normals, and
    #: the approach's time (s) (docs/hands.md, "Pre-shape and approach").
    approach_standoff: float = STANDOFF
    approach_duration: float = APPROACH_S

    def position_for(self, grasp: str | None) -> tuple[float, ...] | None:
        """The object centre for grasp preset ``grasp``: its own in a per-preset table, else
        the common one, else None.  A table without ``grasp`` is a ValueError: the
        fallback, the fingertips' centroid, is another ball position, where the same
        hand behaves differently (docs/hands.md, "The hand spec")."""
        if not self.object_positions or grasp is None:
            return self.object_position
        if grasp not in self.object_positions:
            raise ValueError(
                f"object_position.{grasp}: the spec's table has no position for grasp "
                f"{grasp!r} (it has {', '.join(self.object_positions)})"
            )
        return self.object_positions[grasp]

    def __post_init__(self) -> None:
        if not self.fingers:
            raise ValueError("finger: a hand spec needs at least one [[finger]]")
        names = [f.name for f in self.fingers]
        if len(set(names)) != len(names):
            raise ValueError(f"finger.name: names must be unique, got {names}")
        if not math.isclose(float(sum(q * q for q in self.mount_quat)), 1.0, abs_tol=1e-6):
            raise ValueError(
                f"mount.quat must be a unit quaternion (w, x, y, z), got {self.mount_quat}"
            )
        if math.sqrt(sum(n * n for n in self.palm_normal)) < 1e-9:
            raise ValueError("palm_normal must be a nonzero vector")


def _strings(value, field: str, count: int | None = None) -> tuple[str, ...]:
    if not isinstance(value, list) or not value or not all(isinstance(v, str) and v for v in value):
        raise ValueError(f"{field} must be a non-empty list of names, got {value!r}")
    if count is not None and len(value) != count:
        raise ValueError(f"{field} must name {count} entries (one per joint), got {len(value)}")
    return tuple(value)


def _vector(value, field: str, n: int) -> tuple[float, ...]:
    if (
        not isinstance(value, list)
        or len(value) != n
        or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in value)
    ):
        raise ValueError(f"{field} must be {n} finite numbers, got {value!r}")
    return tuple(float(v) for v in value)


def _finger(entry, index: int) -> FingerSpec:
    where = f"finger[{index}]"
    if not isinstance(entry, dict):
        raise ValueError(f"{where} must be a table")
    unknown = set(entry) - _FINGER_KEYS
    if unknown:
        raise ValueError(f"{where}.{min(unknown)}: unknown key (allowed: {sorted(_FINGER_KEYS)})")
    for key in ("name", "tip"):
        if not isinstance(entry.get(key), str) or not entry[key]:
            raise ValueError(f"{where}.{key} must be a non-empty string")
    joints = _strings(entry.get("joints"), f"{where}.joints")
    actuators = entry.get("actuators")
    surface = entry.get("surface")
    if surface is not None and surface not in SURFACES:
        raise ValueError(f"{where}.surface must be one of {SURFACES}, got {surface!r}")
    tip_site = entry.get("tip_site")
    if tip_site is not None and (not isinstance(tip_site, str) or not tip_site):
        raise ValueError(f"{where}.tip_site must be a non-empty string")
    return FingerSpec(
        name=entry["name"],
        joints=joints,
        tip=entry["tip"],
        actuators=None
        if actuators is None
        else _strings(actuators, f"{where}.actuators", len(joints)),
        tip_site=tip_site,
        surface=surface,
    )


def _approach(value) -> dict[str, float]:
    """The ``approach`` table's stand-off and duration (positive numbers)."""
    if not isinstance(value, dict) or set(value) - {"standoff", "duration"}:
        raise ValueError("approach must be a table {standoff = m, duration = s}")
    out = {}
    for key, v in value.items():
        if (
            not isinstance(v, (int, float))
            or isinstance(v, bool)
            or not (math.isfinite(v) and v > 0)
        ):
            raise ValueError(f"approach.{key} must be a positive number, got {v!r}")
        out[f"approach_{key}"] = float(v)
    return out


def parse_spec(data: dict, base: Path | None = None) -> HandSpec:
    """A :class:`HandSpec` from the TOML table ``data``; ``mjcf`` is resolved against the
    folder ``base``."""
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise ValueError(f"{min(unknown)}: unknown key (allowed: {sorted(_TOP_KEYS)})")
    mjcf = data.get("mjcf")
    if mjcf is not None and (not isinstance(mjcf, str) or not mjcf):
        raise ValueError(f"mjcf must be a file name, got {mjcf!r}")
    fingers = data.get("finger")
    if not isinstance(fingers, list):
        raise ValueError("finger: a hand spec needs [[finger]] tables")
    changes: dict = {}
    mount = data.get("mount", {})
    if not isinstance(mount, dict) or set(mount) - {"pos", "quat"}:
        raise ValueError("mount must be a table {pos = [x, y, z], quat = [w, x, y, z]}")
    if "pos" in mount:
        changes["mount_pos"] = _vector(mount["pos"], "mount.pos", 3)
    if "quat" in mount:
        quat = _vector(mount["quat"], "mount.quat", 4)
        norm = math.sqrt(sum(q * q for q in quat))
        if norm < 1e-9:
            raise ValueError("mount.quat must be a nonzero quaternion")
        changes["mount_quat"] = tuple(q / norm for q in quat)
    if "palm_normal" in data:
        changes["palm_normal"] = _vector(data["palm_normal"], "palm_normal", 3)
    if "armature" in data:
        armature = data["armature"]
        if not isinstance(armature, (int, float)) or not (
            math.isfinite(armature) and armature >= 0
        ):
            raise ValueError(f"armature must be a non-negative number, got {armature!r}")
        changes["armature"] = float(armature)
    if "approach" in data:
        changes.update(_approach(data["approach"]))
    if isinstance(data.get("object_position"), dict):
        changes["object_positions"] = {
            grasp: _vector(v, f"object_position.{grasp}", 3)
            for grasp, v in data["object_position"].items()
        }
    elif "object_position" in data:
        changes["object_position"] = _vector(data["object_position"], "object_position", 3)
    path = None if mjcf is None else (Path(mjcf) if base is None else base / mjcf)
    return HandSpec(
        mjcf=path, fingers=tuple(_finger(f, i) for i, f in enumerate(fingers)), **changes
    )


def read_spec(path: str | Path) -> HandSpec:
    """Read a hand spec file (TOML); its ``mjcf`` is relative to the spec's folder."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as exc:
        raise ValueError(f"hand spec {path}: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"hand spec {path}: not valid TOML: {exc}") from None
    return parse_spec(data, path.parent)
