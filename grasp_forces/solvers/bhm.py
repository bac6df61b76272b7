"""``"bhm"`` and ``"bhm-newton"``: the paper's Grasping Force Generator (Section 3), registered.

Both minimise Φ(P) = tr(W_p P + W_i P⁻¹) (eq. 17, objective ``"bhm"``) over
P = blockdiag(P_i(x_i), f_max − f_n) ≻ 0 with G x = w; the algorithms are in the
:mod:`grasp_forces.bhm` package (docs/bhm.md):

* ``"bhm"``: the discrete projected gradient flow (21)
  (:func:`grasp_forces.bhm.flow.gradient_flow`), the projection formed ``"reduced"``
  (default), ``"block"`` or ``"direct"``;
* ``"bhm-newton"``: damped Newton on Φ restricted to {G x = w}
  (:func:`grasp_forces.bhm.newton.newton`).

Both start from :func:`grasp_forces.bhm.start.feasible_start` and answer "infeasible"
("no strict interior") when no contact forces strictly inside the cones produce the
wrench. ``time_limit`` (seconds, None for none) bounds one solve: status
``"time_limit"`` when it is reached.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from functools import partial

import numpy as np

from grasp_forces.bhm import compiled
from grasp_forces.bhm.flow import check_flow_options, gradient_flow
from grasp_forces.bhm.grasp_data import GraspData, grasp_data
from grasp_forces.bhm.newton import newton
from grasp_forces.bhm.objective import Objective, interior
from grasp_forces.bhm.start import feasible_start, no_start_status
from grasp_forces.problem import BackendResult, ForceProblem
from grasp_forces.registry import register_method
from grasp_forces.validation import boolean, optional_duration, positive_int, tolerance


def _bhm_method(name: str, description: str):
    """The registration shared by ``"bhm"`` and ``"bhm-newton"``: models, objective, warm start."""
    return register_method(
        name,
        models={"fp", "pcwf", "sf"},
        objectives=("bhm",),
        warm_start=True,
        description=description,
        nondimensional=True,
    )


def _setup(problem: ForceProblem, W_p, W_i, tol, max_iter, history, time_limit):
    """The shared options, checked, and the per-grasp data: (data, Φ, U_rᵀw, tol, max_iter, deadline)."""
    boolean(history, "history")
    tol, max_iter = tolerance(tol), positive_int(max_iter, "max_iter")
    limit = optional_duration(time_limit, "time_limit")
    deadline = math.inf if limit is None else time.perf_counter() + limit
    data = grasp_data(problem.grasp)
    return data, data.objective(W_p, W_i), data.reduce(problem.wrench), tol, max_iter, deadline


def _history(obj: Objective, u: np.ndarray, key: str) -> dict:
    """The record ``history=True`` keeps, starting at u: Φ, ``key``, the step, x."""
    return {
        "objective": [obj.value(u)],
        key: [math.nan],
        "step": [math.nan],
        "x": [obj.struct.x_from_u(u)],
    }


def _finish(
    data: GraspData, result: BackendResult, how: str, history: dict | None
) -> BackendResult:
    """The start used, and the history as arrays (``info["history"]``); no x when infeasible."""
    result.info["start"] = how
    if result.status == "infeasible":
        result.x = np.full(data.struct.m, np.nan)
        result.fun = None
    elif history is not None:
        result.info["history"] = {key: np.array(values) for key, values in history.items()}
    return result


@_bhm_method("bhm", "Buss–Hashimoto–Moore projected gradient flow on P ≻ 0 (paper eq. 21)")
def solve_bhm(
    problem: ForceProblem,
    *,
    W_p=None,
    W_i=None,
    projection: str = "reduced",
    metric: str = "barrier",
    step: str = "bb",
    tol: float = 1e-9,
    max_iter: int = 20000,
    history: bool = False,
    time_limit: float | None = None,
) -> BackendResult:
    """The gradient flow (21) in the ``metric`` ``"barrier"`` (default) or ``"frobenius"`` (the paper's: ``projection`` ``"reduced"``, ``"block"`` or ``"direct"``), ``step`` rule ``"bb"`` or ``"doubling"``."""
    check_flow_options(projection, metric, step)
    data, obj, w_r, tol, max_iter, deadline = _setup(
        problem, W_p, W_i, tol, max_iter, history, time_limit
    )
    u, how = feasible_start(problem, data, obj, w_r)
    if u is None:
        return BackendResult(np.full(problem.grasp.m, np.nan), no_start_status(how), how)
    record = _history(obj, u, "step_norm") if history else None
    result = gradient_flow(data, obj, u, projection, step, tol, max_iter, record, deadline, metric)
    result.info["projection"], result.info["metric"] = projection, metric
    return _finish(data, result, how, record)


@_bhm_method("bhm-newton", "Newton's method on the BHM objective Φ restricted to G x = w")
def solve_bhm_newton(
    problem: ForceProblem,
    *,
    W_p=None,
    W_i=None,
    tol: float = 1e-8,
    max_iter: int = 50,
    history: bool = False,
    time_limit: float | None = None,
) -> BackendResult:
    """Damped Newton on Φ(P(x)) with G x = w; warm-started, a few iterations per tick."""
    if (
        W_p is None
        and W_i is None
        and history is False
        and time_limit is None
        and problem.grasp.rank == 6
    ):
        result = compiled.solve(
            problem, tolerance(tol), positive_int(max_iter, "max_iter")
        )  # the default case
        if result is not None:
            return result
    data, obj, w_r, tol, max_iter, deadline = _setup(
        problem, W_p, W_i, tol, max_iter, history, time_limit
    )
    restart: Callable[[], tuple[np.ndarray | None, str]] | None = None
    warm = None if problem.warm_start is None else data.struct.u_from_x(problem.warm_start)
    state = None if warm is None else interior(data.struct, warm, data.f_max_list)
    if warm is not None and state is not None:
        u, how = warm, "warm"
        restart = partial(feasible_start, problem, data, obj, w_r)
    else:
        start, how = feasible_start(problem, data, obj, w_r)
        if start is None:
            return BackendResult(np.full(problem.grasp.m, np.nan), no_start_status(how), how)
        u, state = start, interior(data.struct, start, data.f_max_list)
    record = _history(obj, u, "decrement") if history else None
    result = newton(data, obj, u, state, w_r, tol, max_iter, record, restart, deadline)
    if how == "squeeze" and result.status in ("max_iter", "error"):
        # Newton can crawl from a squeeze start deep in a narrow valley (docs/bhm.md, "Feasible
        # start"): once more from the SOCP's start, with a budget of its own, as the kernel does.
        start, how = feasible_start(problem, data, obj, w_r, warm=False, squeeze=False)
        if start is None:
            return BackendResult(np.full(problem.grasp.m, np.nan), no_start_status(how), how)
        state = interior(data.struct, start, data.f_max_list)
        if record is not None:  # the history goes on from the new start
            for key, values in _history(obj, start, "decrement").items():
                record[key] += values
        first = result.nit
        result = newton(data, obj, start, state, w_r, tol, max_iter, record, None, deadline)
        result.nit += first
    return _finish(data, result, how, record)
