"""Polyhedral friction cones ("friction pyramids") shared by the ``lp`` and ``qp`` methods.

Each exact cone of docs/conventions.md is a circular cone in scaled coordinates,
‖v‖ ≤ μ f_n, with v = (f_t1, f_t2) for PCWF and v = (f_t1, f_t2, μ m_n/μ_t) for SF
(the elliptic soft-finger cone; :mod:`grasp_forces.cones`). The unit ball
‖v‖ ≤ 1 is replaced by a polytope {v : a_j·v ≤ h_j}, so each cone becomes the
linear rows a_j·v − h_j μ f_n ≤ 0:

* ``"outer"``: tangent half-spaces at N unit directions d_j (a_j = d_j, h_j = 1), a
  circumscribed polytope — the pyramid contains the exact cone;
* ``"inner"``: the facets of the convex hull of the same directions, an inscribed
  polytope — the pyramid lies inside the exact cone (h_j < 1).

The directions are N equally spaced angles on the circle (PCWF) and, for SF, a
latitude–longitude grid with the same spacing 2π/N in both angles: N longitudes on
the latitudes −π/2 + 2πj/N strictly between the poles (⌈N/2⌉ − 1 rings; for odd N
they are not symmetric about the equator), plus the two poles. Every direction for N
is one for 2N (the grid for 2N halves both spacings), so along N, 2N, 4N, … both
approximations tighten monotonically: inner objective ≥ exact ≥ outer, with the gap
shrinking. (For N → N + 1 the direction sets are not nested and no order is promised.)
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog
from scipy.spatial import ConvexHull

from grasp_forces.grasp import Grasp
from grasp_forces.problem import BackendResult, ForceProblem, acceptance_tol
from grasp_forces.validation import OptionError, choice, positive_int

APPROXIMATIONS = ("inner", "outer")
#: The most facets a pyramid may have: a soft-finger pyramid has about N²/2 rows per
#: contact (N = 64: ~2000 outer, ~4000 inner), and beyond this the exact cones of
#: ``socp`` are the better tool.
MAX_FACETS = 64

#: scipy.optimize.linprog status → the library's status vocabulary.
_LINPROG_STATUS = {0: "optimal", 1: "max_iter", 2: "infeasible", 3: "error", 4: "error"}
#: HiGHS's own model status 2, "Model error" (e.g. coefficients beyond its infinity), which
#: scipy reports with the status of infeasibility.
_HIGHS_MODEL_ERROR = re.compile(r"HiGHS Status 2\b")


def linprog_status(res) -> str:
    """The library's status of a ``linprog(method="highs")`` result: a HiGHS model error is an
    "error", never "infeasible"."""
    if res.status == 2 and _HIGHS_MODEL_ERROR.search(str(res.message)):
        return "error"
    return _LINPROG_STATUS.get(res.status, "error")


def check_options(facets, approximation) -> int:
    """Validate the pyramid options shared by ``lp`` and ``qp``; returns ``facets`` as an int."""
    choice(approximation, "approximation", APPROXIMATIONS)
    facets = positive_int(facets, "facets", minimum=3)
    if facets > MAX_FACETS:
        raise OptionError(
            f"facets: at most {MAX_FACETS} (got {facets}); use method 'socp' for the exact cones"
        )
    return facets


@lru_cache(maxsize=64)
def directions(dim: int, facets: int) -> np.ndarray:
    """Unit directions d_j in R^dim (dim 2: the circle; dim 3: a lat-long grid of the sphere)."""
    azimuth = 2.0 * math.pi * np.arange(facets) / facets
    ring = np.column_stack((np.cos(azimuth), np.sin(azimuth)))
    if dim == 2:
        return ring
    # latitudes −π/2 + 2πj/N < π/2, j ≥ 1: spacing 2π/N, so N's grid is a subset of 2N's
    steps = np.arange(1, (facets + 1) // 2)
    latitudes = -0.5 * math.pi + 2.0 * math.pi * steps / facets
    points = [
        np.column_stack((math.cos(lat) * ring, np.full(facets, math.sin(lat)))) for lat in latitudes
    ]
    poles = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]])
    return np.vstack(points + [poles])


@lru_cache(maxsize=64)
def unit_ball_halfspaces(
    dim: int, facets: int, approximation: str
) -> tuple[np.ndarray, np.ndarray]:
    """(a, h): unit normals and offsets of a polytope {v : a v ≤ h} approximating ‖v‖ ≤ 1."""
    d = directions(dim, facets)
    if approximation == "outer":
        return d, np.ones(len(d))
    hull = ConvexHull(d)
    # Qhull triangulates coplanar facets: keep each distinct plane once.
    planes = np.unique(np.round(hull.equations, 12), axis=0)
    return planes[:, :-1], -planes[:, -1]


def contact_rows(contact, facets: int, approximation: str) -> np.ndarray:
    """H_i with H_i x_i ≤ 0 ⇔ x_i in the pyramid (FP: no rows; f_n ≥ 0 is a bound)."""
    if contact.model == "fp":
        return np.zeros((0, 1))
    mu = contact.mu
    if contact.model == "pcwf":
        a, h = unit_ball_halfspaces(2, facets, approximation)
        return np.column_stack((a[:, 0], a[:, 1], -mu * h))
    a, h = unit_ball_halfspaces(3, facets, approximation)
    return np.column_stack((a[:, 0], a[:, 1], -mu * h, a[:, 2] * contact.spin_scale))


@dataclass(frozen=True, eq=False)
class Pyramid:
    """The linearised cones of a grasp: A x ≤ 0 and lb ≤ x ≤ ub (f_n ≥ 0, f_n ≤ f_max)."""

    A: sp.csr_matrix
    lb: np.ndarray
    ub: np.ndarray
    row_norms: np.ndarray

    @classmethod
    def build(cls, grasp: Grasp, facets: int, approximation: str) -> Pyramid:
        m = grasp.m
        blocks = []
        for offset, contact in zip(grasp.offsets, grasp.contacts):
            rows = contact_rows(contact, facets, approximation)
            block = np.zeros((rows.shape[0], m))
            block[:, offset : offset + contact.dim] = rows
            blocks.append(block)
        A = np.vstack(blocks)
        lb = np.full(m, -np.inf)
        ub = np.full(m, np.inf)
        lb[grasp.normal_indices] = 0.0
        for index, contact in zip(grasp.normal_indices, grasp.contacts):
            if contact.f_max is not None:
                ub[index] = contact.f_max
        A_sparse = sp.csr_matrix(A)
        row_norms = np.linalg.norm(A, axis=1)
        for array in (A_sparse.data, A_sparse.indices, A_sparse.indptr, lb, ub, row_norms):
            array.setflags(write=False)
        return cls(A_sparse, lb, ub, row_norms)

    @classmethod
    def of(cls, grasp: Grasp, facets: int, approximation: str) -> Pyramid:
        """The grasp's pyramid for (facets, approximation), built once and dropped with the grasp
        (the arrays are read-only: it is shared by every solve)."""
        return grasp.derived(
            ("pyramid", facets, approximation), lambda g: cls.build(g, facets, approximation)
        )

    def inequalities(self) -> tuple[sp.csc_matrix, np.ndarray]:
        """(C, d) with C x ≤ d: the pyramid rows and the finite bounds as rows (for QP backends
        that reject infinite bounds)."""
        eye = sp.eye(len(self.lb), format="csr")
        low = np.flatnonzero(np.isfinite(self.lb))
        high = np.flatnonzero(np.isfinite(self.ub))
        C = sp.vstack((self.A, -eye[low], eye[high]), format="csc")
        return C, np.concatenate((np.zeros(self.A.shape[0]), -self.lb[low], self.ub[high]))

    def margin(self, x: np.ndarray) -> float:
        """Smallest signed distance of x inside the pyramid and bounds (N); negative outside."""
        inside = -(self.A @ x) / self.row_norms if self.A.shape[0] else np.array([np.inf])
        return float(min(inside.min(), (x - self.lb).min(), (self.ub - x).min()))


def pyramid_check(
    result: BackendResult, problem: ForceProblem, pyramid: Pyramid, margin: float | None = None
) -> BackendResult:
    """Reject an "optimal" x that leaves its own pyramid (the library cannot check an outer one);
    ``margin``: :meth:`Pyramid.margin` of x where the backend has it already."""
    if result.status != "optimal":
        return result
    if margin is None:
        margin = pyramid.margin(result.x)
    result.info["pyramid_margin"] = margin
    tol = acceptance_tol(problem.wrench)
    if not margin >= -tol:
        result.status = "error"
        result.message += f"; rejected: friction pyramid violated by {-margin:.3e} N"
    return result


def solve_pyramid_lp(
    problem: ForceProblem, pyramid: Pyramid, cost: np.ndarray, tol: float, max_iter: int | None
):
    """HiGHS on min cᵀx s.t. G x = w, A x ≤ 0, lb ≤ x ≤ ub; returns scipy's OptimizeResult."""
    options = {"primal_feasibility_tolerance": tol, "dual_feasibility_tolerance": tol}
    if max_iter is not None:
        options["maxiter"] = int(max_iter)
    return linprog(
        cost,
        A_ub=pyramid.A if pyramid.A.shape[0] else None,
        b_ub=np.zeros(pyramid.A.shape[0]) if pyramid.A.shape[0] else None,
        A_eq=problem.G,
        b_eq=problem.wrench,
        bounds=np.column_stack((pyramid.lb, pyramid.ub)),
        method="highs",
        options=options,
    )
