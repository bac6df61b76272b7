"""A grasp: an ordered set of contacts, its grasp map and its quality metrics."""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import cached_property

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from grasp_forces._validate import positive_scalar
from grasp_forces.cones import ConeMargins, soc_map
from grasp_forces.conic import ConeBlocks, solve_conic
from grasp_forces.contact import Contact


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
        self.offsets = np.concatenate(([0], np.cumsum(dims))).astype(int)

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
        """Positions of the normal forces f_n within x."""
        return np.array([o + c.contact_model.normal_index for o, c in zip(self.offsets, self.contacts)])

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
        return np.hstack([c.grasp_map() for c in self.contacts])

    @cached_property
    def _wrench_complement(self) -> np.ndarray:
        """Orthonormal basis (rows) of range(G)^⊥: the wrenches no contact forces can apply."""
        U, s, _ = np.linalg.svd(self._grasp_map)
        rank = int((s > 1e-10 * max(s[0], 1.0)).sum()) if len(s) else 0
        return U[:, rank:].T

    def unreachable(self, wrench: np.ndarray) -> float:
        """‖(I − G G⁺) w‖: the part of ``wrench`` outside range(G) (0 for a rank-6 G)."""
        N = self._wrench_complement
        return float(np.linalg.norm(N @ wrench)) if len(N) else 0.0

    # --- forces --------------------------------------------------------------------
    @cached_property
    def _force_maps(self) -> tuple[np.ndarray, np.ndarray]:
        """Block maps x ↦ stacked object-frame forces and spin moments (3k × m each)."""
        forces = np.zeros((3 * len(self), self.m))
        moments = np.zeros((3 * len(self), self.m))
        for i, (s, c) in enumerate(zip(self.slices(), self.contacts)):
            forces[3 * i : 3 * i + 3, s] = c.frame @ c.contact_model.basis[:3]
            moments[3 * i : 3 * i + 3, s] = c.frame @ c.contact_model.basis[3:]
        return forces, moments

    def object_forces(self, x: np.ndarray) -> np.ndarray:
        """k × 3 contact forces in the object frame (what each finger applies)."""
        return (self._force_maps[0] @ x).reshape(-1, 3)

    def object_moments(self, x: np.ndarray) -> np.ndarray:
        """k × 3 spin moments in the object frame (non-zero for soft fingers only)."""
        return (self._force_maps[1] @ x).reshape(-1, 3)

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
        blocks = ConeBlocks.empty()
        G = self._grasp_map
        normals = np.zeros(n)
        normals[self.normal_indices] = 1.0
        blocks.zero_A += [np.hstack((G, np.zeros((6, 1)))), normals[None, :]]
        blocks.zero_b += [np.zeros(6), np.ones(1)]
        for offset, contact in zip(self.offsets, self.contacts):
            rows = np.zeros((max(1, soc_map(contact).shape[0]), n))
            if contact.model == "fp":
                rows[0, offset] = -1.0
                rows[0, -1] = 1.0  # t − f_n ≤ 0
                blocks.nonneg_A.append(rows)
                blocks.nonneg_b.append(np.zeros(1))
                continue
            rows[:, offset : offset + contact.dim] = -soc_map(contact)
            rows[0, -1] = 1.0  # first SOC entry μ f_n − t
            blocks.soc_A.append(rows)
            blocks.soc_b.append(np.zeros(rows.shape[0]))
        A, b, cones = blocks.assemble(n)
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
        if np.linalg.matrix_rank(self._grasp_map) < 6:
            return False
        return self.internal_force_margin() > tol

    # --- quality metrics -------------------------------------------------------------
    def singular_values(self) -> np.ndarray:
        return np.linalg.svd(self._grasp_map, compute_uv=False)

    def sigma_min(self) -> float:
        """Smallest singular value of G (Li & Sastry): distance from losing a wrench direction."""
        s = self.singular_values()
        return float(s[-1]) if len(s) == 6 else 0.0

    def isotropy(self) -> float:
        """σ_min/σ_max of G, in [0, 1]; 1 is an isotropic grasp."""
        s = self.singular_values()
        return float(s[-1] / s[0]) if len(s) == 6 and s[0] > 0 else 0.0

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
        if torque_scale is None:
            torque_scale = max(float(np.linalg.norm(c.position)) for c in self.contacts) or 1.0
        torque_scale = positive_scalar(torque_scale, "torque_scale")
        scale = np.concatenate((np.ones(3), np.full(3, 1.0 / torque_scale)))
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
        if np.linalg.matrix_rank(points) < 6:
            return 0.0
        try:
            hull = ConvexHull(points)
        except QhullError:
            return 0.0
        # hull.equations: n·w + d ≤ 0 inside, with unit n; the distance from 0 is −d.
        return float(max(0.0, (-hull.equations[:, -1]).min()))
