"""A grasp: an ordered set of contacts, its grasp map and its quality metrics."""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import cached_property, lru_cache

import numpy as np
from scipy.linalg import lapack
from scipy.spatial import ConvexHull, QhullError

from grasp_forces.cones import ConeMargins
from grasp_forces.conic import ConeRows, assemble, cone_rows, solve_conic
from grasp_forces.contact import MODEL_COLUMNS, MODELS, Contact, contact_frames, stacked_grasp_map
from grasp_forces.validation import finite_array, positive_scalar

#: Relative rank tolerance: singular values ≤ RANK_RTOL · max(σ₀, 1) count as zero. The one
#: rank rule of the package (range tests, force closure, metrics); max(σ₀, 1) keeps it
#: absolute for tiny grasps, where σ₀ (≈ √k for the force rows) is below 1.
RANK_RTOL = 1e-10


def numerical_rank(singular_values: np.ndarray) -> int:
    """Number of singular values above RANK_RTOL · max(σ₀, 1) (σ sorted descending)."""
    s = np.asarray(singular_values)
    return int((s > RANK_RTOL * max(float(s[0]), 1.0)).sum()) if len(s) else 0


#: :func:`full_rank_certified` accepts when its lower bound on σ_min/σ_max exceeds this: far
#: above RANK_RTOL, so the rounding of the 6 × 6 Cholesky factorisation cannot matter.
CERTIFY_RTOL = 1e-6


def full_rank_certified(G: np.ndarray) -> bool:
    """True when rank G = 6 is proven without an SVD: a Cholesky factor R of G Gᵀ gives
    σ_min(G) = σ_min(R) ≥ 1/‖R⁻¹‖_F, and σ_max(G) ≤ ‖G‖_F; accepted when the ratio of
    these bounds exceeds CERTIFY_RTOL (≫ RANK_RTOL, so :func:`numerical_rank` agrees).
    False means "not proven" (rank-deficient or badly conditioned): use the SVD."""
    if G.shape[1] < 6:
        return False
    gram = G @ G.T
    factor, info = lapack.dpotrf(gram)
    if info != 0:
        return False
    inverse, info = lapack.dtrtri(factor)
    if info != 0:
        return False
    inverse_norm2 = float(np.einsum("ij,ij->", inverse, inverse))
    sigma_max_bound = math.sqrt(float(np.trace(gram)))
    return math.isfinite(inverse_norm2) and 1.0 > CERTIFY_RTOL * max(
        sigma_max_bound, 1.0
    ) * math.sqrt(inverse_norm2)


def _read_only(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


@lru_cache(maxsize=512)
def _model_columns(models: tuple) -> np.ndarray:
    """Columns of :func:`stacked_grasp_map`'s 4k-column block used by each contact's model."""
    return _read_only(
        np.array(
            [4 * i + c for i, model in enumerate(models) for c in MODEL_COLUMNS[model]],
            dtype=np.intp,
        )
    )


def _per_contact(value, k: int, name: str) -> list:
    """A scalar (or str) broadcast to k entries, or a length-k sequence as a list."""
    if value is None or isinstance(value, (str, int, float, np.number)):
        return [value] * k
    values = list(value) if not isinstance(value, np.ndarray) else value.tolist()
    if len(values) != k:
        raise ValueError(f"{name}: expected a scalar or {k} values, got {len(values)}")
    return values


def _positive_per_contact(value, k: int, name: str, optional: bool) -> list:
    values = _per_contact(value, k, name)
    if optional and value is None:
        return values
    return [
        None if (optional and v is None) else positive_scalar(v, f"{name}[{i}]")
        for i, v in enumerate(values)
    ]


class Grasp:
    """Contacts on one object, in order; x stacks their coordinates in that order.

    ``Grasp(contacts)`` takes :class:`Contact` objects; :meth:`from_arrays` builds the same
    grasp from stacked positions and normals with vectorised checks (a controller that
    rebuilds its grasp every tick). Everything derived from the contacts — G, its rank
    and SVD, the cone rows and margins — is computed on first use and cached.
    """

    def __init__(self, contacts: Sequence[Contact]):
        contacts = tuple(contacts)
        if not contacts:
            raise ValueError("contacts: a grasp needs at least one contact")
        for i, contact in enumerate(contacts):
            if not isinstance(contact, Contact):
                raise ValueError(f"contacts[{i}]: expected a Contact, got {type(contact).__name__}")
        self._setup(contacts)

    def _setup(self, contacts: tuple) -> None:
        self.contacts = contacts
        self._derived: dict = {}
        offsets = [0]
        for c in contacts:
            offsets.append(offsets[-1] + MODELS[c.model].dim)
        self.offsets = _read_only(np.array(offsets))
        self.m = offsets[-1]
        """Number of contact coordinates (columns of G)."""

    @classmethod
    def from_arrays(
        cls,
        positions,
        normals,
        mu=0.5,
        model="pcwf",
        torsional_mu=None,
        tangents=None,
        f_max=None,
    ) -> Grasp:
        """The grasp of k contacts given as arrays: the same as ``Grasp([Contact(positions[i],
        normals[i], mu[i], model[i], torsional_mu[i], tangents[i], f_max[i]) ...])``, checked
        and framed in a few vectorised operations.

        ``positions``, ``normals`` (inward, normalised here): (k, 3); ``tangents``: None or
        (k, 3); ``mu``, ``torsional_mu``, ``f_max``: a scalar for every contact or a length-k
        sequence (``None`` entries: no μ_t / no limit); ``model``: a name or k names.
        Bad input raises ValueError naming the field (and the contact, ``normals[2]``).
        """
        P = finite_array(positions, "positions")
        if P.ndim != 2 or P.shape[1] != 3 or len(P) == 0:
            raise ValueError(f"positions: expected shape (k, 3) with k ≥ 1, got {P.shape}")
        k = len(P)
        N = finite_array(normals, "normals", (k, 3))
        lengths = np.sqrt(np.einsum("ij,ij->i", N, N))
        if not (lengths >= 1e-12).all():
            raise ValueError(
                f"normals[{int(np.flatnonzero(~(lengths >= 1e-12))[0])}]: must be a non-zero vector"
            )
        if not np.isfinite(lengths).all():  # |n|² overflowed: normalise by the largest entry first
            N /= np.abs(N).max(axis=1, keepdims=True)
            lengths = np.sqrt(np.einsum("ij,ij->i", N, N))
        N /= lengths[:, None]
        models = _per_contact(model, k, "model")
        for i, name in enumerate(models):
            if not isinstance(name, str) or name not in MODELS:
                raise ValueError(
                    f"model[{i}]: unknown contact model {name!r}; choose from {sorted(MODELS)}"
                )
        mus = _positive_per_contact(mu, k, "mu", optional=False)
        mu_ts = _positive_per_contact(torsional_mu, k, "torsional_mu", optional=True)
        for i, (name, mu_t) in enumerate(zip(models, mu_ts)):
            if name == "sf" and mu_t is None:
                raise ValueError(f"torsional_mu[{i}]: required for the soft-finger model 'sf'")
        limits = _positive_per_contact(f_max, k, "f_max", optional=True)
        T = None if tangents is None else finite_array(tangents, "tangents", (k, 3))
        frames = contact_frames(N, T)
        grasp = cls.__new__(cls)
        rows_T = [None] * k if T is None else list(T)
        grasp._setup(
            tuple(
                Contact.from_validated(p, n, m, name, mu_t, t, limit, R)
                for p, n, m, name, mu_t, t, limit, R in zip(
                    P, N, mus, models, mu_ts, rows_T, limits, frames
                )
            )
        )
        grasp.__dict__["_stacked"] = (_read_only(P), _read_only(frames))
        return grasp

    def derived(self, key, build):
        """The per-grasp data a solver keeps under ``key`` (any hashable), built once by
        ``build(grasp)`` and dropped with the grasp: the one per-grasp cache of the package.
        The value is shared by every solve of the grasp, so it must be treated as read-only."""
        found = self._derived.get(key)
        if found is None:
            found = self._derived[key] = build(self)
        return found

    def scaled(self, length: float, force: float) -> Grasp:
        """The same grasp in units of ``length`` m and ``force`` N: positions and μ_t divided
        by ``length``, f_max by ``force``; normals, frames and μ unchanged."""
        contacts = tuple(
            Contact.from_validated(
                c.position / length,
                c.normal,
                c.mu,
                c.model,
                None if c.torsional_mu is None else c.torsional_mu / length,
                c.tangent,
                None if c.f_max is None else c.f_max / force,
                c.frame,
            )
            for c in self.contacts
        )
        grasp = Grasp.__new__(Grasp)
        grasp._setup(contacts)
        return grasp

    def __len__(self) -> int:
        return len(self.contacts)

    def __repr__(self) -> str:
        models = ", ".join(c.model for c in self.contacts)
        return f"Grasp({len(self)} contacts: {models})"

    @cached_property
    def models(self) -> frozenset[str]:
        return frozenset(c.model for c in self.contacts)

    @cached_property
    def limited(self) -> bool:
        """Whether some contact has an actuator limit f_max."""
        return any(c.f_max is not None for c in self.contacts)

    @cached_property
    def normal_selector(self) -> np.ndarray:
        """The m-vector with 1 at the normal forces f_n and 0 elsewhere: Σ f_n = selector · x
        (read-only)."""
        selector = np.zeros(self.m)
        selector[self.normal_indices] = 1.0
        return _read_only(selector)

    @cached_property
    def normal_indices(self) -> np.ndarray:
        """Positions of the normal forces f_n within x (read-only)."""
        return _read_only(
            np.array(
                [o + c.contact_model.normal_index for o, c in zip(self.offsets, self.contacts)]
            )
        )

    def slices(self) -> list[slice]:
        return [slice(int(a), int(b)) for a, b in zip(self.offsets[:-1], self.offsets[1:])]

    def split(self, x: np.ndarray) -> list[np.ndarray]:
        """x ↦ (x_1, …, x_k), each in its contact frame."""
        return [x[s] for s in self.slices()]

    def grasp_map(self) -> np.ndarray:
        """G = [G_1 … G_k] ∈ R^{6×m} (MLS eq. 5.14); a fresh copy each call."""
        return self.G.copy()

    @cached_property
    def _stacked(self) -> tuple[np.ndarray, np.ndarray]:
        """(positions (k, 3), frames (k, 3, 3)) of the contacts."""
        return np.array([c.position for c in self.contacts]), np.array(
            [c.frame for c in self.contacts]
        )

    @property
    def stacked(self) -> tuple[np.ndarray, np.ndarray]:
        """(positions (k, 3), frames (k, 3, 3)) of the contacts, stacked once per grasp."""
        return self._stacked

    @cached_property
    def G(self) -> np.ndarray:
        """G itself, cached and read-only (backends get it as ``ForceProblem.G``); to
        transform it, copy it first, as :meth:`grasp_map` does."""
        models = tuple(c.model for c in self.contacts)
        return _read_only(stacked_grasp_map(*self._stacked, _model_columns(models)))

    @cached_property
    def svd(self) -> tuple[np.ndarray, np.ndarray]:
        """(U, σ) of G, computed once per grasp and shared by every rank and range test."""
        U, s, _ = np.linalg.svd(self.G)
        return _read_only(U), _read_only(s)

    @cached_property
    def rank(self) -> int:
        """Numerical rank of G (:func:`numerical_rank`); full rank is certified without an SVD
        when :func:`full_rank_certified` can."""
        if full_rank_certified(self.G):
            return 6
        return numerical_rank(self.svd[1])

    @cached_property
    def _wrench_complement(self) -> np.ndarray:
        """Orthonormal basis (rows) of range(G)^⊥: the wrenches no contact forces can apply."""
        if self.rank == 6:
            return _read_only(np.zeros((0, 6)))
        return _read_only(self.svd[0][:, self.rank :].T.copy())

    @property
    def range_complement(self) -> np.ndarray:
        """The (r, 6) orthonormal rows spanning range(G)^⊥ (r = 0 for a rank-6 G); read-only."""
        return self._wrench_complement

    def unreachable(self, wrench: np.ndarray) -> float:
        """‖(I − G G⁺) w‖: the part of ``wrench`` outside range(G) (0 for a rank-6 G)."""
        if self.rank == 6:
            return 0.0
        N = self._wrench_complement
        return float(np.linalg.norm(N @ wrench))

    def project_to_range(self, wrench: np.ndarray) -> np.ndarray:
        """G G⁺ w: the wrench with its part outside range(G) removed (w itself at rank 6)."""
        if self.rank == 6:
            return wrench
        N = self._wrench_complement
        return wrench - N.T @ (N @ wrench)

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
    def cones(self) -> ConeRows:
        """The cones and f_max limits as conic rows over x (:func:`grasp_forces.conic.cone_rows`),
        read-only."""
        return cone_rows(self)

    @cached_property
    def _cone_margins(self) -> ConeMargins:
        return ConeMargins(self.contacts, self.offsets)

    @cached_property
    def cone_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(model codes, μ, μ_t, f_max) of the contacts as the compiled kernels take them
        (μ_t 1 where a model has none, f_max +inf where a contact has none); read-only."""
        from grasp_forces.kernels import MODEL_CODES  # compiled kernels import this module

        contacts = self.contacts
        models = np.array([MODEL_CODES[c.model] for c in contacts], dtype=np.int64)
        mu = np.array([c.mu for c in contacts])
        mu_t = np.array([c.torsional_mu or 1.0 for c in contacts])
        f_max = np.array([math.inf if c.f_max is None else c.f_max for c in contacts])
        return _read_only(models), _read_only(mu), _read_only(mu_t), _read_only(f_max)

    @cached_property
    def _margin_kernel(self) -> tuple:
        """(the compiled min-margin kernel, model codes, μ, μ_t, f_max) of the contacts."""
        from grasp_forces import kernels  # compiled kernels import this module: bound late

        return (kernels.cone_margin, *self.cone_arrays)

    def cone_margins(self, x: np.ndarray) -> np.ndarray:
        """Per-contact signed distance of x inside its cone (:class:`grasp_forces.cones.ConeMargins`)."""
        return self._cone_margins(np.asarray(x, dtype=float))

    def cone_margin(self, x: np.ndarray) -> float:
        """Smallest per-contact cone margin (negative when some contact is outside its cone).

        NaN when x is not finite. One compiled call (:func:`grasp_forces.kernels.cone_margin`,
        the formulas of :class:`grasp_forces.cones.ConeMargins`); an x whose squared norm
        overflows is left to :meth:`cone_margins`."""
        x = np.asarray(x, dtype=float)
        if x.shape == (self.m,):
            squared = x.dot(x)
            if math.isfinite(squared):
                kernel, models, mu, mu_t, f_max = self._margin_kernel
                return kernel(x, models, mu, mu_t, f_max)
            if math.isnan(squared):  # NaN: no margin
                return math.nan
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
        zero_A = np.vstack((np.hstack((self.G, np.zeros((6, 1)))), normals))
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
        L = (
            self.default_torque_scale()
            if torque_scale is None
            else positive_scalar(torque_scale, "torque_scale")
        )
        return np.concatenate((np.ones(3), np.full(3, 1.0 / L)))

    def singular_values(self, torque_scale: float | None = None) -> np.ndarray:
        """Singular values of diag(1, 1, 1, 1/L, 1/L, 1/L) G, L = ``torque_scale`` (m).

        Moments (N·m) are divided by L so that they compare with forces (N); L defaults to
        :meth:`default_torque_scale`, as in :meth:`ferrari_canny`. ``torque_scale=1``
        gives the singular values of G itself in SI units.
        """
        if torque_scale is None or float(torque_scale) != 1.0:
            return np.linalg.svd(
                self.G * self._wrench_scale(torque_scale)[:, None], compute_uv=False
            )
        return self.svd[1].copy()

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

    def ferrari_canny(
        self, facets: int = 8, torque_scale: float | None = None, tol: float = 1e-9
    ) -> float:
        """Ferrari–Canny ε (L1 metric): radius of the largest wrench ball in the hull of unit-force wrenches.

        Each friction cone is discretised by an inscribed pyramid of ``facets`` edges
        with unit normal force (soft-finger cones add the pure spin moments ±μ_t);
        the primitive wrenches are the edges mapped by G_i, with moments divided by
        ``torque_scale`` (default: the largest contact distance from the object
        origin) so forces and moments are commensurate. ε is the smallest distance
        from the origin to a facet of their convex hull (the L1 or "sum of normal
        forces ≤ 1" grasp wrench space), exactly 0 when the origin is not strictly inside:
        when that distance is ≤ ``tol`` · max(1, largest primitive wrench), as
        :meth:`force_closure` decides with its margin, the origin is taken to lie on the
        boundary of the hull (round-off in qhull's facets is far above 1e-17).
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
        epsilon = float((-hull.equations[:, -1]).min())
        size = max(1.0, float(np.sqrt(np.einsum("ij,ij->i", points, points)).max()))
        return epsilon if epsilon > tol * size else 0.0
