"""A grasp: an ordered set of contacts, its grasp map and its quality metrics."""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import cached_property

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from grasp_forces._validate import positive_scalar
from grasp_forces.cones import ConeMargins
from grasp_forces.conic import ConeRows, assemble, cone_rows, solve_conic
from grasp_forces.contact import Contact

#: Relative rank tolerance: singular values ≤ RANK_RTOL · max(σ₀, 1) count as zero. The one
#: rank rule of the package (range tests, force closure, metrics); max(σ₀, 1) keeps it
#: absolute for tiny grasps, where σ₀ (≈ √k for the force rows) is below 1.
RANK_RTOL = 1e-10


def numerical_rank(singular_values: np.ndarray) -> int:
    """Number of singular values above RANK_RTOL · max(σ₀, 1) (σ sorted descending)."""
    s = np.asarray(singular_values)
    return int((s > RANK_RTOL * max(float(s[0]), 1.0)).sum()) if len(s) else 0


def _read_only(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


class Grasp:
    """Contacts on one object, in order; x stacks their coordinates in that order."""

    def __init__(self, contacts: Sequence[Contact]):
        contacts = tuple(contacts)
        if not contacts:
            raise ValueError("contacts: a grasp needs at least one contact")
        for i, contact in enumerate(contacts):
            if not isinstance(contact, Contact):
                raise ValueError(f"contacts[{i}]: expected a Contact, got {type(contact).__name__}")
        self.contacts = contacts
        dims = [c.dim for c in contacts]
        self.offsets = _read_only(np.concatenate(([0], np.cumsum(dims))).astype(int))

    def __len__(self) -> int:
        return len(self.contacts)

    def __repr__(self) -> str:
        models = ", ".join(c.model for c in self.contacts)
        return f"Grasp({len(self)} contacts: {models})"

    @property
    def m(self) -> int:
        """Number of contact coordinates (columns of G)."""
        return int(self.offsets[-1])

    @cached_property
    def models(self) -> frozenset[str]:
        return frozenset(c.model for c in self.contacts)

    @cached_property
    def normal_indices(self) -> np.ndarray:
        """Positions of the normal forces f_n within x (read-only)."""
        return _read_only(np.array([o + c.contact_model.normal_index for o, c in zip(self.offsets, self.contacts)]))

    def slices(self) -> list[slice]:
        return [slice(int(a), int(b)) for a, b in zip(self.offsets[:-1], self.offsets[1:])]

    def split(self, x: np.ndarray) -> list[np.ndarray]:
        """x ↦ (x_1, …, x_k), each in its contact frame."""
        return [x[s] for s in self.slices()]

    def grasp_map(self) -> np.ndarray:
        """G = [G_1 … G_k] ∈ R^{6×m} (MLS eq. 5.14); a fresh copy each call."""
        return self._grasp_map.copy()

    @cached_property
    def _grasp_map(self) -> np.ndarray:
        """G itself, cached and read-only: backends get it as ``ForceProblem.G`` and must
        not write into it (copy first, as :meth:`grasp_map` does)."""
        return _read_only(np.hstack([c.grasp_map() for c in self.contacts]))

    @cached_property
    def _svd(self) -> tuple[np.ndarray, np.ndarray]:
        """(U, σ) of G, computed once per grasp and shared by every rank and range test."""
        U, s, _ = np.linalg.svd(self._grasp_map)
        return _read_only(U), _read_only(s)

    @property
    def rank(self) -> int:
        """Numerical rank of G (:func:`numerical_rank`)."""
        return numerical_rank(self._svd[1])

    @cached_property
    def _wrench_complement(self) -> np.ndarray:
        """Orthonormal basis (rows) of range(G)^⊥: the wrenches no contact forces can apply."""
        return _read_only(self._svd[0][:, self.rank :].T.copy())

    def unreachable(self, wrench: np.ndarray) -> float:
        """‖(I − G G⁺) w‖: the part of ``wrench`` outside range(G) (0 for a rank-6 G)."""
        N = self._wrench_complement
        return float(np.linalg.norm(N @ wrench)) if len(N) else 0.0

    def project_to_range(self, wrench: np.ndarray) -> np.ndarray:
        """G G⁺ w: the wrench with its part outside range(G) removed (w itself at rank 6)."""
        N = self._wrench_complement
        return wrench - N.T @ (N @ wrench) if len(N) else wrench

    # --- forces --------------------------------------------------------------------
    @cached_property
    def _force_maps(self) -> tuple[np.ndarray, np.ndarray]:
        """Block maps x ↦ stacked object-frame forces and spin moments (3k × m each)."""
        forces = np.zeros((3 * len(self), self.m))
        moments = np.zeros((3 * len(self), self.m))
        for i, (s, c) in enumerate(zip(self.slices(), self.contacts)):
            forces[3 * i : 3 * i + 3, s] = c.frame @ c.contact_model.basis[:3]
            moments[3 * i : 3 * i + 3, s] = c.frame @ c.contact_model.basis[3:]
        return _read_only(forces), _read_only(moments)

    def object_forces(self, x: np.ndarray) -> np.ndarray:
        """k × 3 contact forces in the object frame (what each finger applies)."""
        return (self._force_maps[0] @ x).reshape(-1, 3)

    def object_moments(self, x: np.ndarray) -> np.ndarray:
        """k × 3 spin moments in the object frame (non-zero for soft fingers only)."""
        return (self._force_maps[1] @ x).reshape(-1, 3)

    @cached_property
    def _cone_rows(self) -> ConeRows:
        """The cones and f_max limits as conic rows over x (:func:`grasp_forces.conic.cone_rows`)."""
        return cone_rows(self)

    @cached_property
    def _cone_margins(self) -> ConeMargins:
        return ConeMargins(self.contacts, self.offsets)

    def cone_margins(self, x: np.ndarray) -> np.ndarray:
        """Per-contact signed distance of x inside its cone (:class:`grasp_forces.cones.ConeMargins`)."""
        return self._cone_margins(np.asarray(x, dtype=float))

    def cone_margin(self, x: np.ndarray) -> float:
        """Smallest per-contact cone margin (negative when some contact is outside its cone)."""
        return float(self.cone_margins(x).min())

    # --- force closure -------------------------------------------------------------
    def internal_force_margin(self) -> float:
        """max t such that some internal force x (G x = 0, Σ f_n = 1) lies t inside every cone.

        The shifted cones are S_i x_i − t e_1 ∈ SOC (f_n − t ≥ 0 for FP), so t > 0 iff
        an internal force exists in the interior of FC. Solved exactly as an SOCP.
        """
        m = self.m
        n = m + 1  # variables (x, t); minimise −t
        normals = np.zeros((1, n))
        normals[0, self.normal_indices] = 1.0
        zero_A = np.vstack((np.hstack((self._grasp_map, np.zeros((6, 1)))), normals))
        zero_b = np.append(np.zeros(6), 1.0)
        A, b, cones = assemble(n, zero_A, zero_b, cone_rows(self, n, shift=m, f_max=False))
        q = np.zeros(n)
        q[-1] = -1.0
        result = solve_conic(None, q, A, b, cones)
        if result.status == "infeasible":  # no internal force with Σ f_n = 1 at all
            return -math.inf
        if result.status != "optimal":
            raise RuntimeError(f"force-closure SOCP failed: {result.message}")
        return float(result.x[-1])

    def force_closure(self, tol: float = 1e-9) -> bool:
        """Exact force-closure test (MLS Prop. 5.2): rank G = 6 and an internal force in int FC."""
        if self.rank < 6:
            return False
        return self.internal_force_margin() > tol

    # --- quality metrics -------------------------------------------------------------
    def default_torque_scale(self) -> float:
        """The length that makes moments commensurate with forces in the quality metrics:
        the largest contact distance from the object origin (1 m if every contact is at it)."""
        return max(float(np.linalg.norm(c.position)) for c in self.contacts) or 1.0

    def _wrench_scale(self, torque_scale: float | None) -> np.ndarray:
        L = self.default_torque_scale() if torque_scale is None else positive_scalar(torque_scale, "torque_scale")
        return np.concatenate((np.ones(3), np.full(3, 1.0 / L)))

    def singular_values(self, torque_scale: float | None = None) -> np.ndarray:
        """Singular values of diag(1, 1, 1, 1/L, 1/L, 1/L) G, L = ``torque_scale`` (m).

        Moments (N·m) are divided by L so that they compare with forces (N); L defaults to
        :meth:`default_torque_scale`, as in :meth:`ferrari_canny`. ``torque_scale=1``
        gives the singular values of G itself in SI units.
        """
        if torque_scale is None or float(torque_scale) != 1.0:
            return np.linalg.svd(self._grasp_map * self._wrench_scale(torque_scale)[:, None], compute_uv=False)
        return self._svd[1].copy()

    def sigma_min(self, torque_scale: float | None = None) -> float:
        """Smallest singular value of the moment-scaled G (Li & Sastry): distance from losing a
        wrench direction, in N per unit contact force (see :meth:`singular_values`); 0 when rank G < 6."""
        if self.rank < 6:
            return 0.0
        return float(self.singular_values(torque_scale)[-1])

    def isotropy(self, torque_scale: float | None = None) -> float:
        """σ_min/σ_max of the moment-scaled G (:meth:`singular_values`), in [0, 1]; 1 is isotropic."""
        if self.rank < 6:
            return 0.0
        s = self.singular_values(torque_scale)
        return float(s[-1] / s[0])

    def ferrari_canny(self, facets: int = 8, torque_scale: float | None = None) -> float:
        """Ferrari–Canny ε (L1 metric): radius of the largest wrench ball in the hull of unit-force wrenches.

        Each friction cone is discretised by an inscribed pyramid of ``facets`` edges
        with unit normal force (soft-finger cones add the pure spin moments ±μ_t);
        the primitive wrenches are the edges mapped by G_i, with moments divided by
        ``torque_scale`` (default: the largest contact distance from the object
        origin) so forces and moments are commensurate. ε is the smallest distance
        from the origin to a facet of their convex hull (the L1 or "sum of normal
        forces ≤ 1" grasp wrench space), 0 when the origin is not strictly inside.
        """
        if facets < 3:
            raise ValueError("facets: need at least 3 pyramid edges")
        scale = self._wrench_scale(torque_scale)
        angles = 2.0 * np.pi * np.arange(facets) / facets
        wrenches = []
        for contact in self.contacts:
            Gi = contact.grasp_map() * scale[:, None]
            if contact.model == "fp":
                wrenches.append(Gi[:, 0])
                continue
            edges = np.zeros((facets, contact.dim))
            edges[:, 0] = contact.mu * np.cos(angles)
            edges[:, 1] = contact.mu * np.sin(angles)
            edges[:, 2] = 1.0
            if contact.model == "sf":
                spins = np.zeros((2, 4))
                spins[:, 2] = 1.0
                spins[:, 3] = [contact.torsional_mu, -contact.torsional_mu]
                edges = np.vstack((edges, spins))
            wrenches.extend(edges @ Gi.T)
        points = np.array(wrenches)
        if numerical_rank(np.linalg.svd(points, compute_uv=False)) < 6:
            return 0.0
        try:
            hull = ConvexHull(points)
        except QhullError:
            return 0.0
        # hull.equations: n·w + d ≤ 0 inside, with unit n; the distance from 0 is −d.
        return float(max(0.0, (-hull.equations[:, -1]).min()))
