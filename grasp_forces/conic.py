"""Thin wrapper over Clarabel's conic interior-point solver, and the shared cone rows.

Clarabel solves  min ½ xᵀPx + qᵀx  s.t.  A x + s = b,  s ∈ K  with K a product of
zero, non-negative and second-order cones. The problem builders in this package
assemble (P, q, A, b, K) with numpy/scipy.sparse and call :func:`solve_conic`, so no
modelling layer runs on the hot path.

:func:`cone_rows` is the one place that writes a grasp's friction cones (and f_max
limits) as rows of A x + s = b, optionally shifted by a margin variable t; the
``socp`` backend, :meth:`grasp_forces.Grasp.internal_force_margin` and the BHM
start-point SOCP all build on it. :func:`assemble` stacks them with equality (and
extra non-negative) rows straight into CSC form.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import clarabel
import numpy as np
import scipy.sparse as sp

from grasp_forces.cones import soc_map

#: Clarabel status → the library's status vocabulary. "Almost" statuses are Clarabel's
#: reduced-accuracy ones: kept (the message says so) and left to the library's own
#: residual and cone check in :func:`grasp_forces.solve`.
_STATUS = {
    "Solved": "optimal",
    "AlmostSolved": "optimal",
    "PrimalInfeasible": "infeasible",
    "AlmostPrimalInfeasible": "infeasible",
    "DualInfeasible": "error",
    "AlmostDualInfeasible": "error",
    "MaxIterations": "max_iter",
    "MaxTime": "max_iter",
}


@dataclass
class ConicResult:
    x: np.ndarray
    status: str
    message: str
    iterations: int


@dataclass
class ConeBlocks:
    """Rows of A x + s = b grouped by cone: zero, non-negative, then SOCs (dense blocks)."""

    zero_A: list
    zero_b: list
    nonneg_A: list
    nonneg_b: list
    soc_A: list
    soc_b: list

    @classmethod
    def empty(cls) -> "ConeBlocks":
        return cls([], [], [], [], [], [])

    def assemble(self, n: int):
        """Stack the blocks into (A, b, cones) in Clarabel's order."""
        blocks_A = self.zero_A + self.nonneg_A + self.soc_A
        blocks_b = self.zero_b + self.nonneg_b + self.soc_b
        A = sp.csc_matrix(np.vstack(blocks_A)) if blocks_A else sp.csc_matrix((0, n))
        b = np.concatenate(blocks_b) if blocks_b else np.zeros(0)
        cones = []
        n_zero = sum(len(r) for r in self.zero_b)
        n_nonneg = sum(len(r) for r in self.nonneg_b)
        if n_zero:
            cones.append(clarabel.ZeroConeT(n_zero))
        if n_nonneg:
            cones.append(clarabel.NonnegativeConeT(n_nonneg))
        cones.extend(clarabel.SecondOrderConeT(len(r)) for r in self.soc_b)
        return A, b, cones


@dataclass(frozen=True, eq=False)
class ConeRows:
    """A grasp's cones as rows A x + s = b, s ∈ R₊^{n_nonneg} × SOC(d₁) × … (COO triplets).

    Non-negative rows come first (FP: f_n − t ≥ 0; f_max: f_max − f_n − t ≥ 0), then
    one block per PCWF/SF contact in contact order: S_i x_i − t e₁ ∈ SOC
    (:func:`grasp_forces.cones.soc_map`). t is the ``shift`` variable, absent (0) unless
    given. The arrays are read-only.
    """

    rows: np.ndarray
    cols: np.ndarray
    vals: np.ndarray
    b: np.ndarray
    n: int
    n_nonneg: int
    soc_dims: tuple[int, ...]

    @property
    def size(self) -> int:
        return len(self.b)

    def dense(self) -> np.ndarray:
        """A as a dense (size × n) array."""
        A = np.zeros((self.size, self.n))
        A[self.rows, self.cols] = self.vals
        return A

    def cones(self) -> list:
        """Clarabel cones of these rows (non-negative, then the SOCs)."""
        cones = [clarabel.NonnegativeConeT(self.n_nonneg)] if self.n_nonneg else []
        return cones + [clarabel.SecondOrderConeT(d) for d in self.soc_dims]


def cone_rows(grasp, n: int | None = None, shift: int | None = None, f_max: bool = True) -> ConeRows:
    """The rows of ``grasp``'s friction cones over n ≥ m variables (x first).

    ``shift``: index of a margin variable t subtracted from every cone (the rows then
    say each contact lies t inside its cone, and t below f_max); ``f_max``: include the
    actuator limits f_n ≤ f_max.
    """
    n = grasp.m if n is None else int(n)
    rows: list[int] = []
    cols: list[int] = []
    vals: list[float] = []
    b: list[float] = []

    def row(entries, rhs):
        r = len(b)
        for col, val in entries:
            rows.append(r)
            cols.append(col)
            vals.append(val)
        if shift is not None:
            rows.append(r)
            cols.append(shift)
            vals.append(1.0)
        b.append(rhs)

    soc = []
    for offset, contact in zip(grasp.offsets, grasp.contacts):
        n_idx = int(offset) + contact.contact_model.normal_index
        if contact.model == "fp":
            row([(n_idx, -1.0)], 0.0)
        else:
            soc.append((int(offset), contact))
        if f_max and contact.f_max is not None:
            row([(n_idx, 1.0)], contact.f_max)
    n_nonneg = len(b)
    soc_dims = []
    for offset, contact in soc:
        S = soc_map(contact)
        for i in range(S.shape[0]):
            r = len(b)
            for j in np.flatnonzero(S[i]):
                rows.append(r)
                cols.append(offset + int(j))
                vals.append(-float(S[i, j]))
            if shift is not None and i == 0:
                rows.append(r)
                cols.append(shift)
                vals.append(1.0)
            b.append(0.0)
        soc_dims.append(S.shape[0])
    arrays = [np.array(rows, dtype=np.int64), np.array(cols, dtype=np.int64), np.array(vals, dtype=float), np.array(b)]
    for array in arrays:
        array.setflags(write=False)
    return ConeRows(*arrays, n, n_nonneg, tuple(soc_dims))


def assemble(n: int, zero_A: np.ndarray, zero_b: np.ndarray, cones: ConeRows, nonneg_A=None, nonneg_b=None):
    """(A, b, K) in Clarabel's order — zero rows, extra non-negative rows, then ``cones`` —
    with A built straight in CSC form (no dense stacking, no format conversion)."""
    zero_A = np.asarray(zero_A, dtype=float).reshape(-1, n)
    extra_A = np.zeros((0, n)) if nonneg_A is None else np.asarray(nonneg_A, dtype=float).reshape(-1, n)
    extra_b = np.zeros(0) if nonneg_b is None else np.asarray(nonneg_b, dtype=float)
    dense = np.vstack((zero_A, extra_A)) if len(extra_A) else zero_A
    dense_rows, dense_cols = np.nonzero(dense)
    top = dense.shape[0]
    rows = np.concatenate((dense_rows, cones.rows + top))
    cols = np.concatenate((dense_cols, cones.cols))
    vals = np.concatenate((dense[dense_rows, dense_cols], cones.vals))
    order = np.lexsort((rows, cols))
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(cols, minlength=n), out=indptr[1:])
    A = sp.csc_matrix((vals[order], rows[order], indptr), shape=(top + cones.size, n))
    b = np.concatenate((np.asarray(zero_b, dtype=float), extra_b, cones.b))
    K = []
    if len(zero_A):
        K.append(clarabel.ZeroConeT(len(zero_A)))
    n_nonneg = len(extra_A) + cones.n_nonneg
    if n_nonneg:
        K.append(clarabel.NonnegativeConeT(n_nonneg))
    K.extend(clarabel.SecondOrderConeT(d) for d in cones.soc_dims)
    return A, b, K


def upper_csc(P) -> sp.csc_matrix:
    """The upper triangle of a symmetric P in CSC form, as Clarabel takes it."""
    return sp.triu(sp.csc_matrix(P), format="csc")


@lru_cache(maxsize=32)
def settings(tol: float = 1e-9, max_iter: int = 200, verbose: bool = False) -> clarabel.DefaultSettings:
    """Clarabel settings for one (tol, max_iter, verbose), built once (Clarabel copies them)."""
    s = clarabel.DefaultSettings()
    s.verbose = verbose
    s.max_iter = int(max_iter)
    s.tol_gap_abs = tol
    s.tol_gap_rel = tol
    s.tol_feas = tol
    s.tol_infeas_abs = tol
    s.tol_infeas_rel = tol
    return s


def solve_conic(
    P, q, A, b, cones, *, tol: float = 1e-9, max_iter: int = 200, verbose: bool = False, P_upper: bool = False
) -> ConicResult:
    """Solve one conic problem with Clarabel; map its status to the library's.

    ``P`` is None (a linear cost) or symmetric; pass ``P_upper=True`` when it already is
    the upper triangle in CSC form (:func:`upper_csc`), to skip the conversion.
    """
    n = len(q)
    if P is None:
        P = sp.csc_matrix((n, n))
    elif not P_upper:
        P = upper_csc(P)
    if not sp.issparse(A):
        A = sp.csc_matrix(A)
    try:
        solution = clarabel.DefaultSolver(
            P, np.asarray(q, float), A, np.asarray(b, float), cones, settings(float(tol), int(max_iter), bool(verbose))
        ).solve()
    except BaseException as exc:  # Clarabel raises a pyo3 PanicException (a BaseException)
        if isinstance(exc, (KeyboardInterrupt, SystemExit)):
            raise
        return ConicResult(np.full(n, np.nan), "error", f"Clarabel failed: {exc}", 0)
    name = str(solution.status).split(".")[-1]
    status = _STATUS.get(name, "error")
    message = f"Clarabel: {name}"
    x = np.array(solution.x, dtype=float)
    if status == "infeasible":
        x = np.full(n, np.nan)
    return ConicResult(x, status, message, int(solution.iterations))
