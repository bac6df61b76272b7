"""Contact models and the per-contact wrench map (MLS §5.2).

Frames, coordinate order and signs are defined in docs/conventions.md: a contact is
given in the object frame, its normal points *into* the object, and the contact
coordinates x_i are the force (and, for a soft finger, the spin moment) that the finger
applies to the object, written in the contact frame C_i whose z axis is that normal.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from grasp_forces._validate import finite_vector, positive_scalar


@dataclass(frozen=True)
class ContactModel:
    """A contact model: which components of the contact wrench a finger can apply.

    ``basis`` is the wrench basis B_i (6 × dim) in the contact frame, columns ordered
    as the coordinates x_i; ``normal_index`` is the position of f_n in x_i.
    """

    name: str
    description: str
    coordinates: tuple[str, ...]
    basis: np.ndarray = field(repr=False)

    @property
    def dim(self) -> int:
        return len(self.coordinates)

    @property
    def normal_index(self) -> int:
        return self.coordinates.index("f_n")


def _basis(*rows: int) -> np.ndarray:
    """Wrench basis whose columns are the unit wrenches e_r (r = 0..5 over (f, τ))."""
    basis = np.zeros((6, len(rows)))
    basis[list(rows), range(len(rows))] = 1.0
    return basis


#: The contact models of MLS §5.2, keyed by the names used throughout the library.
MODELS: dict[str, ContactModel] = {
    "fp": ContactModel("fp", "frictionless point contact", ("f_n",), _basis(2)),
    "pcwf": ContactModel(
        "pcwf", "point contact with (Coulomb) friction", ("f_t1", "f_t2", "f_n"), _basis(0, 1, 2)
    ),
    "sf": ContactModel(
        "sf",
        "soft finger (elliptic friction cone with spin moment)",
        ("f_t1", "f_t2", "f_n", "m_n"),
        _basis(0, 1, 2, 5),
    ),
}


def hat(v: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix v̂ with v̂ w = v × w (MLS eq. 2.4)."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b for 3-vectors (np.cross costs ~10x more on single vectors)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def default_tangent(normal: np.ndarray) -> np.ndarray:
    """The deterministic first tangent of docs/conventions.md.

    The projection of e_x onto the tangent plane, or of e_y when the normal is within
    about 26° of ±e_x (so the projection never degenerates).
    """
    axis = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) <= 0.9 else np.array([0.0, 1.0, 0.0])
    t = axis - axis.dot(normal) * normal
    return t / np.linalg.norm(t)


def contact_frame(normal: np.ndarray, tangent: np.ndarray | None = None) -> np.ndarray:
    """Rotation R_oc whose columns are the contact-frame axes (x, y, z = normal)."""
    if tangent is None:
        x = default_tangent(normal)
    else:
        x = tangent - tangent.dot(normal) * normal
        norm = np.linalg.norm(x)
        if norm < 1e-9:
            raise ValueError("tangent: must not be parallel to the normal")
        x = x / norm
    return np.column_stack((x, cross(normal, x), normal))


@dataclass(frozen=True, eq=False)
class Contact:
    """One finger contact on the object.

    Parameters
    ----------
    position : (3,) array
        Contact point in the object frame (m).
    normal : (3,) array
        Inward surface normal in the object frame: the direction the finger pushes.
        Normalised on construction.
    mu : float
        Coulomb friction coefficient (> 0; ignored by ``"fp"``).
    model : {"fp", "pcwf", "sf"}
        Contact model (see :data:`MODELS`).
    torsional_mu : float, optional
        Soft-finger torsional coefficient μ_t, a length in metres: the spin moment is
        bounded by μ_t f_n. Required for ``"sf"``.
    tangent : (3,) array, optional
        First tangent axis of the contact frame; projected onto the tangent plane.
        Defaults to :func:`default_tangent`.
    f_max : float, optional
        Upper limit on the normal force (an actuator limit, N).
    """

    position: np.ndarray
    normal: np.ndarray
    mu: float = 0.5
    model: str = "pcwf"
    torsional_mu: float | None = None
    tangent: np.ndarray | None = None
    f_max: float | None = None

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ValueError(f"model: unknown contact model {self.model!r}; choose from {sorted(MODELS)}")
        position = finite_vector(self.position, 3, "position")
        normal = finite_vector(self.normal, 3, "normal")
        norm = np.linalg.norm(normal)
        if norm < 1e-12:
            raise ValueError("normal: must be a non-zero vector")
        mu = positive_scalar(self.mu, "mu")
        torsional_mu = self.torsional_mu
        if self.model == "sf":
            if torsional_mu is None:
                raise ValueError("torsional_mu: required for the soft-finger model 'sf'")
            torsional_mu = positive_scalar(torsional_mu, "torsional_mu")
        elif torsional_mu is not None:
            torsional_mu = positive_scalar(torsional_mu, "torsional_mu")
        tangent = None if self.tangent is None else finite_vector(self.tangent, 3, "tangent")
        f_max = None if self.f_max is None else positive_scalar(self.f_max, "f_max")
        normal = normal / norm
        frame = contact_frame(normal, tangent)
        for name, value in (
            ("position", position),
            ("normal", normal),
            ("mu", mu),
            ("torsional_mu", torsional_mu),
            ("tangent", tangent),
            ("f_max", f_max),
            ("frame", frame),
        ):
            object.__setattr__(self, name, value)
        for array in (position, normal, frame):
            array.setflags(write=False)

    frame: np.ndarray = field(init=False, repr=False)
    """R_oc: columns are the contact-frame axes in the object frame."""

    @property
    def contact_model(self) -> ContactModel:
        return MODELS[self.model]

    @property
    def dim(self) -> int:
        return self.contact_model.dim

    def grasp_map(self) -> np.ndarray:
        """G_i = Ad^T_{g_oc⁻¹} B_i (MLS eq. 5.13): x_i ↦ object wrench (f, τ) about O."""
        basis = self.contact_model.basis
        R = self.frame
        force = R @ basis[:3]
        moment = hat(self.position) @ force + R @ basis[3:]
        return np.vstack((force, moment))
