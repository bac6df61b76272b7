"""Thin wrapper over Clarabel's conic interior-point solver.

Clarabel solves  min ½ xᵀPx + qᵀx  s.t.  A x + s = b,  s ∈ K  with K a product of
zero, non-negative and second-order cones. The problem builders in this package
assemble (P, q, A, b, K) with numpy/scipy.sparse and call :func:`solve_conic`, so no
modelling layer runs on the hot path.
"""

from __future__ import annotations

from dataclasses import dataclass

import clarabel
import numpy as np
import scipy.sparse as sp

#: Clarabel status → the library's status vocabulary.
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
    """Rows of A x + s = b grouped by cone: zero, non-negative, then SOCs."""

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


def solve_conic(P, q, A, b, cones, *, tol: float = 1e-9, max_iter: int = 200, verbose: bool = False) -> ConicResult:
    """Solve one conic problem with Clarabel; map its status to the library's."""
    settings = clarabel.DefaultSettings()
    settings.verbose = verbose
    settings.max_iter = int(max_iter)
    settings.tol_gap_abs = tol
    settings.tol_gap_rel = tol
    settings.tol_feas = tol
    settings.tol_infeas_abs = tol
    settings.tol_infeas_rel = tol
    n = len(q)
    P = sp.csc_matrix((n, n)) if P is None else sp.triu(sp.csc_matrix(P), format="csc")
    try:
        solution = clarabel.DefaultSolver(P, np.asarray(q, float), A, np.asarray(b, float), cones, settings).solve()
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
