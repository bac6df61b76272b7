"""``"lp"``: friction pyramids and a linear cost, solved by HiGHS (``scipy.optimize.linprog``).

The classical grasp-force LP (the linearised-friction formulations the paper cites in
Section 3): min Σ f_n s.t. G x = w, x_i in an N-facet pyramid
(:mod:`grasp_forces.pyramid`), 0 ≤ f_n ≤ f_max.

Only ``"min_normal"`` is offered: an LP has a linear cost, and ``"min_norm"`` (xᵀWx)
is quadratic — use ``"qp"`` for it over the same pyramid.

With ``approximation="outer"`` the pyramid contains the exact cone, so x may lie
outside the exact cone by design; the backend then checks the pyramid itself and
returns ``exact_cone=False``. :func:`grasp_forces.solve` still checks G x = w and the
exact cones: an x outside them is reported as ``"error"`` ("outer approximation: …")
with x and the objective kept — a valid lower bound on the exact optimum — and an x
inside them is the exact optimum as well (``Solution.exact_cone``).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog

from grasp_forces._validate import positive_int, tolerance
from grasp_forces.api import acceptance_tol
from grasp_forces.problem import BackendResult, ForceProblem
from grasp_forces.pyramid import Pyramid, check_options
from grasp_forces.registry import register_method

#: scipy.optimize.linprog status → the library's status vocabulary.
_STATUS = {0: "optimal", 1: "max_iter", 2: "infeasible", 3: "error", 4: "error"}


def pyramid_check(result: BackendResult, problem: ForceProblem, pyramid: Pyramid) -> BackendResult:
    """Reject an "optimal" x that leaves its own pyramid (the library cannot check an outer one)."""
    if result.status != "optimal":
        return result
    margin = pyramid.margin(result.x)
    result.info["pyramid_margin"] = margin
    tol = acceptance_tol(problem.wrench)
    if not margin >= -tol:
        result.status = "error"
        result.message += f"; rejected: friction pyramid violated by {-margin:.3e} N"
    return result


def solve_pyramid_lp(problem: ForceProblem, pyramid: Pyramid, cost: np.ndarray, tol: float, max_iter: int | None):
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


@register_method(
    "lp",
    models={"fp", "pcwf", "sf"},
    objectives=("min_normal",),
    description="N-facet friction pyramids (inner or outer), min Σ f_n by HiGHS",
)
def solve_lp(
    problem: ForceProblem,
    *,
    facets: int = 8,
    approximation: str = "inner",
    tol: float = 1e-9,
    max_iter: int | None = None,
) -> BackendResult:
    """Friction-pyramid LP; ``approximation`` is ``"inner"`` (safe) or ``"outer"`` (a lower bound)."""
    facets = check_options(facets, approximation)
    tol = tolerance(tol)
    max_iter = positive_int(max_iter, "max_iter", allow_none=True)
    pyramid = Pyramid.of(problem.grasp, facets, approximation)
    cost = np.zeros(problem.grasp.m)
    cost[problem.grasp.normal_indices] = 1.0
    res = solve_pyramid_lp(problem, pyramid, cost, tol, max_iter)
    status = _STATUS.get(res.status, "error")
    x = np.asarray(res.x, float) if res.x is not None and status != "infeasible" else np.full(problem.grasp.m, np.nan)
    info = {"backend": "highs", "facets": facets, "approximation": approximation, "rows": pyramid.A.shape[0]}
    result = BackendResult(
        x, status, f"HiGHS: {res.message}", int(getattr(res, "nit", 0) or 0),
        exact_cone=approximation == "inner", info=info,
    )
    return pyramid_check(result, problem, pyramid)
