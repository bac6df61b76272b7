"""``"socp"``: exact friction cones as second-order cones (MLS §5.3; paper eq. 12).

Two paths to the same problem:

* ``backend="clarabel"`` (default, the hot path): the conic data are assembled with
  numpy/scipy.sparse and handed to Clarabel directly;
* ``backend="cvxpy"``: the same problem modelled in cvxpy and solved by any installed
  conic solver (``cvxpy_solver``), for cross-checks.

Constraints: G x = w; S_i x_i ∈ SOC (PCWF, SF; :func:`grasp_forces.cones.soc_map`);
f_n ≥ 0 (FP); f_n ≤ f_max where a contact has a limit. Objectives: ``"min_normal"``
(Σ f_n, a linear cost) and ``"min_norm"`` (xᵀWx, a convex quadratic).
"""

from __future__ import annotations

import numpy as np

from grasp_forces.cones import soc_map
from grasp_forces.conic import ConeBlocks, solve_conic
from grasp_forces.problem import BackendResult, ForceProblem
from grasp_forces.registry import register_method


def conic_data(problem: ForceProblem):
    """(P, q, A, b, cones) of the SOCP in Clarabel's form (A x + s = b, s ∈ K)."""
    grasp = problem.grasp
    m = grasp.m
    blocks = ConeBlocks.empty()
    blocks.zero_A.append(problem.G)
    blocks.zero_b.append(problem.wrench)
    for offset, contact in zip(grasp.offsets, grasp.contacts):
        n_idx = offset + contact.contact_model.normal_index
        if contact.model == "fp":
            row = np.zeros((1, m))
            row[0, n_idx] = -1.0
            blocks.nonneg_A.append(row)
            blocks.nonneg_b.append(np.zeros(1))
        else:
            S = soc_map(contact)
            rows = np.zeros((S.shape[0], m))
            rows[:, offset : offset + contact.dim] = -S
            blocks.soc_A.append(rows)
            blocks.soc_b.append(np.zeros(S.shape[0]))
        if contact.f_max is not None:
            row = np.zeros((1, m))
            row[0, n_idx] = 1.0
            blocks.nonneg_A.append(row)
            blocks.nonneg_b.append(np.array([contact.f_max]))
    A, b, cones = blocks.assemble(m)
    q = np.zeros(m)
    P = None
    if problem.objective == "min_normal":
        q[grasp.normal_indices] = 1.0
    else:
        P = 2.0 * problem.weight_matrix()
    return P, q, A, b, cones


def _solve_cvxpy(problem: ForceProblem, solver: str, tol: float, max_iter: int, verbose: bool) -> BackendResult:
    import cvxpy as cp

    if solver.upper() not in cp.installed_solvers():
        raise ValueError(f"cvxpy_solver: {solver!r} is not installed; installed: {cp.installed_solvers()}")
    grasp = problem.grasp
    x = cp.Variable(grasp.m)
    constraints = [problem.G @ x == problem.wrench]
    for s, contact in zip(grasp.slices(), grasp.contacts):
        xi = x[s]
        f_n = xi[contact.contact_model.normal_index]
        if contact.model == "fp":
            constraints.append(f_n >= 0)
        else:
            y = soc_map(contact) @ xi
            constraints.append(cp.SOC(y[0], y[1:]))
        if contact.f_max is not None:
            constraints.append(f_n <= contact.f_max)
    if problem.objective == "min_normal":
        cost = cp.sum(x[grasp.normal_indices])
    else:
        cost = cp.quad_form(x, cp.psd_wrap(problem.weight_matrix()))
    cvx = cp.Problem(cp.Minimize(cost), constraints)
    solver_options = {}
    if solver.upper() == "CLARABEL":
        solver_options = {"tol_gap_abs": tol, "tol_gap_rel": tol, "tol_feas": tol, "max_iter": max_iter}
    elif solver.upper() == "ECOS":
        solver_options = {"abstol": tol, "reltol": tol, "feastol": tol, "max_iters": max_iter}
    elif solver.upper() == "SCS":
        solver_options = {"eps_abs": tol, "eps_rel": tol}
    try:
        cvx.solve(solver=solver.upper(), verbose=verbose, **solver_options)
    except cp.SolverError as exc:
        return BackendResult(np.full(grasp.m, np.nan), "error", f"cvxpy/{solver}: {exc}")
    stats = cvx.solver_stats
    iterations = int(stats.num_iters or 0) if stats is not None else 0
    info = {"backend": f"cvxpy/{solver.upper()}"}
    if cvx.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
        return BackendResult(np.asarray(x.value, float), "optimal", f"cvxpy/{solver}: {cvx.status}", iterations, info=info)
    if cvx.status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
        return BackendResult(np.full(grasp.m, np.nan), "infeasible", f"cvxpy/{solver}: {cvx.status}", iterations, info=info)
    if cvx.status == cp.USER_LIMIT:
        value = np.full(grasp.m, np.nan) if x.value is None else np.asarray(x.value, float)
        return BackendResult(value, "max_iter", f"cvxpy/{solver}: {cvx.status}", iterations, info=info)
    return BackendResult(np.full(grasp.m, np.nan), "error", f"cvxpy/{solver}: {cvx.status}", iterations, info=info)


@register_method(
    "socp",
    models={"fp", "pcwf", "sf"},
    objectives=("min_normal", "min_norm"),
    description="exact friction cones as an SOCP (Clarabel direct, or cvxpy with any conic solver)",
)
def solve_socp(
    problem: ForceProblem,
    *,
    backend: str = "clarabel",
    cvxpy_solver: str = "CLARABEL",
    tol: float = 1e-9,
    max_iter: int = 200,
    verbose: bool = False,
) -> BackendResult:
    """Exact-cone SOCP; ``backend`` is ``"clarabel"`` (direct) or ``"cvxpy"``."""
    if backend == "cvxpy":
        return _solve_cvxpy(problem, cvxpy_solver, tol, max_iter, verbose)
    if backend != "clarabel":
        raise ValueError(f"backend: expected 'clarabel' or 'cvxpy', got {backend!r}")
    P, q, A, b, cones = conic_data(problem)
    result = solve_conic(P, q, A, b, cones, tol=tol, max_iter=max_iter, verbose=verbose)
    return BackendResult(result.x, result.status, result.message, result.iterations, info={"backend": "clarabel"})
