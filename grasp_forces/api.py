"""``solve``: the library's single entry point for grasp-force distribution."""

from __future__ import annotations

import time

import numpy as np

from grasp_forces._validate import finite_array, finite_vector
from grasp_forces.grasp import Grasp
from grasp_forces.problem import STATUSES, BackendResult, ForceProblem, Solution
from grasp_forces.registry import MethodInfo, get_method

#: Relative tolerance of the library's own acceptance check of every returned x:
#: ‖Gx − w‖ and the cone violation must both be ≤ CHECK_TOL · (1 + ‖w‖).
CHECK_TOL = 1e-6


def objective_value(problem: ForceProblem, x: np.ndarray) -> float | None:
    """The objectives the library evaluates itself: Σ f_n and xᵀWx."""
    if problem.objective == "min_normal":
        return float(x[problem.grasp.normal_indices].sum())
    if problem.objective == "min_norm":
        return float(x @ problem.weight_matrix() @ x)
    return None


def _check_problem(info: MethodInfo, grasp: Grasp, objective: str, options: dict) -> None:
    if objective not in info.objectives:
        raise ValueError(
            f"objective: method {info.name!r} does not support {objective!r}; supported: {list(info.objectives)}"
        )
    unsupported = grasp.models - info.models
    if unsupported:
        raise ValueError(
            f"model: method {info.name!r} does not support contact model(s) {sorted(unsupported)}; "
            f"supported: {sorted(info.models)}"
        )
    unknown = set(options) - set(info.options)
    if unknown:
        raise ValueError(
            f"options: method {info.name!r} has no option(s) {sorted(unknown)}; accepted: {list(info.options)}"
        )


def _weights(weights, m: int) -> np.ndarray | None:
    if weights is None:
        return None
    W = finite_array(weights, "weights")
    if W.shape == (m,):
        W = np.diag(W)
    if W.shape != (m, m):
        raise ValueError(f"weights: expected shape ({m},) or ({m}, {m}), got {W.shape}")
    if not np.allclose(W, W.T) or np.linalg.eigvalsh(W).min() <= 0:
        raise ValueError("weights: must be symmetric positive definite")
    return W


def _warm_start(warm_start, m: int) -> np.ndarray | None:
    if warm_start is None:
        return None
    if isinstance(warm_start, Solution):
        # A failed previous tick carries no usable start: fall back to a cold start.
        return warm_start.x.copy() if warm_start.success and warm_start.x.shape == (m,) else None
    return finite_vector(warm_start, m, "warm_start")


def _verify(result: BackendResult, problem: ForceProblem, residual: float, margin: float) -> tuple[str, str]:
    """The library's acceptance test: an "optimal" x must satisfy G x = w and the cones."""
    status, message = result.status, result.message
    if status not in STATUSES:
        return "error", f"backend returned unknown status {status!r}: {message}"
    if status != "optimal":
        return status, message
    tol = CHECK_TOL * (1.0 + float(np.linalg.norm(problem.wrench)))
    if not np.isfinite(residual) or residual > tol:
        return "error", f"{message}; rejected: residual ‖Gx − w‖ = {residual:.3e} > {tol:.1e}"
    if result.exact_cone and not margin >= -tol:
        return "error", f"{message}; rejected: friction cone violated by {-margin:.3e} N"
    return status, message


def solve(
    grasp: Grasp,
    wrench,
    method: str = "socp",
    objective: str | None = None,
    *,
    weights=None,
    warm_start=None,
    **options,
) -> Solution:
    """Contact forces x in the friction cones with G x = wrench, optimal for ``objective``.

    Parameters
    ----------
    grasp : Grasp
    wrench : (6,) array
        Wrench (force, moment about the object origin) the fingers must apply to the
        object, in the object frame (docs/conventions.md).
    method : str
        A registered method (:func:`available_methods`): ``"socp"``, ``"lp"``, ``"qp"``,
        ``"bhm"``, ``"bhm-newton"``, ``"sdp"``, or a user's.
    objective : str, optional
        ``"min_normal"`` (Σ f_n), ``"min_norm"`` (xᵀWx), ``"bhm"`` (the paper's Φ), as
        the method supports; defaults to the method's own.
    weights : array, optional
        W of ``"min_norm"``: an m-vector (diagonal) or m × m SPD matrix.
    warm_start : Solution or (m,) array, optional
        A previous solution to start from, used by methods that can (see
        ``available_methods()[name].warm_start``); a failed previous solution is ignored.
    **options
        Method-specific options (``available_methods()[name].options``).

    Returns
    -------
    Solution
        Never "optimal" unless x satisfies G x = w and the cones to
        :data:`CHECK_TOL` · (1 + ‖w‖), checked here independently of the backend.
    """
    if not isinstance(grasp, Grasp):
        raise ValueError(f"grasp: expected a Grasp, got {type(grasp).__name__}")
    if not isinstance(method, str):
        raise ValueError(f"method: expected a method name, got {method!r}")
    info = get_method(method)  # the first call imports the backends: not part of solve_time
    start = time.perf_counter()
    objective = info.default_objective if objective is None else objective
    _check_problem(info, grasp, objective, options)
    if weights is not None and objective != "min_norm":
        raise ValueError(f"weights: only the 'min_norm' objective takes weights, not {objective!r}")
    problem = ForceProblem(
        grasp,
        finite_vector(wrench, 6, "wrench"),
        objective,
        _weights(weights, grasp.m),
        _warm_start(warm_start, grasp.m),
    )
    unreachable = grasp.unreachable(problem.wrench)
    try:
        if unreachable > CHECK_TOL * (1.0 + float(np.linalg.norm(problem.wrench))):
            # No x at all gives G x = w; conic solvers stall on such inconsistent, rank-deficient
            # equalities (Clarabel runs to max_iter), so decide it here.
            result = BackendResult(
                np.full(grasp.m, np.nan), "infeasible", f"wrench not in the range of G: ‖(I − GG⁺)w‖ = {unreachable:.3e}"
            )
        else:
            result = info.func(problem, **options)
    except ValueError:
        raise
    except Exception as exc:  # a backend's own failure is reported, never swallowed silently
        result = BackendResult(np.full(grasp.m, np.nan), "error", f"{method} backend failed: {type(exc).__name__}: {exc}")
    x = np.asarray(result.x, dtype=float)
    if x.shape != (grasp.m,):
        x = np.full(grasp.m, np.nan)
        result = BackendResult(x, "error", f"{method} backend returned x of the wrong shape")
    residual = float(np.linalg.norm(problem.G @ x - problem.wrench))
    margin = grasp.cone_margin(x)
    status, message = _verify(result, problem, residual, margin)
    value = objective_value(problem, x)
    if value is None:
        value = float("nan") if result.objective is None else float(result.objective)
    return Solution(
        x=x,
        status=status,
        success=status == "optimal",
        message=message,
        objective=value,
        residual=residual,
        cone_margin=margin,
        iterations=int(result.iterations),
        solve_time=time.perf_counter() - start,
        method=method,
        objective_name=objective,
        grasp=grasp,
        wrench=problem.wrench,
        info=result.info,
    )
