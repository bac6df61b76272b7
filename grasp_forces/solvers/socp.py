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

from functools import cached_property

import numpy as np
import scipy.sparse as sp

from grasp_forces.cones import soc_map
from grasp_forces.conic import assemble, solve_conic, upper_csc
from grasp_forces.cvxpy_helper import run as run_cvxpy
from grasp_forces.problem import BackendResult, ForceProblem
from grasp_forces.registry import register_method
from grasp_forces.validation import OptionError, boolean, choice, positive_int, tolerance

BACKENDS = ("clarabel", "cvxpy")


class SOCPData:
    """The wrench-independent part of a grasp's SOCP, built once per grasp: A in CSC form
    (G rows, then :func:`grasp_forces.conic.cone_rows`), b with the wrench rows zero,
    the cones, the min Σ f_n cost, and P = 2I (identity weights) and P = 0 (upper CSC)."""

    def __init__(self, grasp):
        m = grasp.m
        self.A, b, self.cones = assemble(m, grasp.G, np.zeros(6), grasp.cones)
        b.setflags(write=False)
        self.b = b
        self.q_normal = np.zeros(m)
        self.q_normal[grasp.normal_indices] = 1.0
        self.q_zero = np.zeros(m)
        for array in (self.q_normal, self.q_zero):
            array.setflags(write=False)

    @cached_property
    def P_identity(self) -> sp.csc_matrix:
        return sp.identity(len(self.q_zero), format="csc") * 2.0

    @cached_property
    def P_zero(self) -> sp.csc_matrix:
        """The zero P of a linear cost."""
        return sp.csc_matrix((len(self.q_zero), len(self.q_zero)))


def conic_data(problem: ForceProblem):
    """(P, q, A, b, cones) of the SOCP in Clarabel's form (A x + s = b, s ∈ K).

    P is the upper triangle of 2W in CSC form (the zero P of a linear cost for
    ``"min_normal"``). P, A and the cones are shared by every solve of the grasp: treat
    them as read-only.
    """
    data = problem.grasp.derived("socp", SOCPData)
    b = data.b.copy()
    b[:6] = problem.wrench
    if problem.objective == "min_normal":
        return data.P_zero, data.q_normal, data.A, b, data.cones
    P = data.P_identity if problem.weights is None else upper_csc(2.0 * problem.weights)
    return P, data.q_zero, data.A, b, data.cones


def _solve_cvxpy(
    problem: ForceProblem, solver: str, tol: float, max_iter: int, verbose: bool
) -> BackendResult:
    import cvxpy as cp

    if not isinstance(solver, str) or solver.upper() not in cp.installed_solvers():
        raise OptionError(
            f"cvxpy_solver: {solver!r} is not installed; installed: {cp.installed_solvers()}"
        )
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
    solver = solver.upper()
    status, message, iterations = run_cvxpy(cvx, solver, tol, max_iter, verbose)
    keep = status in ("optimal", "max_iter", "error") and x.value is not None
    value = np.asarray(x.value, float) if keep else np.full(grasp.m, np.nan)
    return BackendResult(value, status, message, iterations, info={"backend": f"cvxpy/{solver}"})


@register_method(
    "socp",
    models={"fp", "pcwf", "sf"},
    objectives=("min_normal", "min_norm"),
    description="exact friction cones as an SOCP (Clarabel direct, or cvxpy with any conic solver)",
    nondimensional=True,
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
    backend = choice(backend, "backend", BACKENDS)
    tol = tolerance(tol)
    max_iter = positive_int(max_iter, "max_iter")
    verbose = boolean(verbose, "verbose")
    if backend == "cvxpy":
        return _solve_cvxpy(problem, cvxpy_solver, tol, max_iter, verbose)
    P, q, A, b, cones = conic_data(problem)
    result = solve_conic(
        P, q, A, b, cones, tol=tol, max_iter=max_iter, verbose=verbose, P_upper=True
    )
    result.info["backend"] = "clarabel"
    return result
