"""The feasible start P₀ ≻ 0 on G x = w of both BHM methods (docs/bhm.md, "Feasible start").

Three tries, cheapest first: the warm start moved onto G x = w, the least-norm forces
plus a squeeze along the internal forces, and the most-interior point of an SOCP. None
succeeds exactly when no contact forces strictly inside the cones (and below f_max)
produce the wrench: the log barrier of Φ needs a strict interior.
"""

from __future__ import annotations

import math

import numpy as np

from grasp_forces.bhm.grasp_data import GraspData
from grasp_forces.bhm.objective import Objective, interior
from grasp_forces.bhm.structure import TRACE_CONSTANTS, U_DIM
from grasp_forces.conic import assemble, cone_rows, solve_conic
from grasp_forces.problem import ForceProblem
from grasp_forces.scaling import FORCE_BAND
from grasp_forces.validation import norm

#: The message of every "infeasible" verdict of the BHM methods begins with this.
NO_INTERIOR = "no strict interior"
#: ... and that of an "error" when the largest margin is within the SOCP's accuracy of 0.
THIN_INTERIOR = "interior too thin to resolve"


def no_start_status(reason: str) -> str:
    """The status of a solve without a feasible start: "infeasible" when certified, else "error"."""
    return "infeasible" if reason.startswith(NO_INTERIOR) else "error"


def squeeze_start(data: GraspData, obj: Objective, w_r: np.ndarray) -> np.ndarray | None:
    """u = u_p + s c: least-norm u_p = G⁺w plus the unit normal pushes c projected onto null(G).

    s doubles until P ≻ 0, then keeps doubling while Φ decreases along the line, so
    the start is within a factor 2 of the best point on it. None when c is not
    strictly inside the cones (the squeeze does not help).
    """
    struct = data.struct
    k = struct.k
    u_p = (data.pinv @ w_r).reshape(k, U_DIM)
    push = np.zeros((k, U_DIM))
    push[:, 0] = struct.mu_a
    c = push - (data.pinv @ (data.G_u @ push.ravel())).reshape(k, U_DIM)
    if interior(struct, c, [math.inf] * len(data.f_max_list)) is None:
        return None
    scale = 1e-3 * (1.0 + np.abs(u_p).max()) / np.abs(c).max()
    best = None
    for _ in range(80):
        u = u_p + scale * c
        phi = obj.value(u)
        if best is not None and not phi < best[0]:
            break
        if math.isfinite(phi):
            best = (phi, u)
        elif best is not None:
            break
        scale *= 2.0
    return None if best is None else best[1]


def force_unit(wrench: np.ndarray) -> float:
    """The unit (N) the start's SOCPs are posed in: the power of two nearest ‖w‖, or 1 where
    its exponent lies in :data:`grasp_forces.scaling.FORCE_BAND` (the band solved as given)
    or w = 0.

    Both SOCPs are homogeneous in (x, t, w, f_max), so their answers in these units are exact
    multiples of those in newtons, but Clarabel's tolerances are then relative to the
    load: posed in newtons at 10⁸ N it ends inaccurate or reports a false "infeasible"."""
    size = norm(wrench)
    exponent = math.floor(math.log2(size) + 0.5) if size > 0.0 else 0
    return 1.0 if FORCE_BAND[0] <= exponent <= FORCE_BAND[1] else math.ldexp(1.0, exponent)


def load_scale(wrench: np.ndarray) -> float:
    """F + ‖w‖ (F = :func:`force_unit`): 1 + ‖w‖ N in the band, ≈ 2‖w‖ outside it. The margin
    cap and, times 1e-9, the strict-interior threshold, so both scale with the load."""
    return force_unit(wrench) + norm(wrench)


def _unit_problem(problem: ForceProblem, data: GraspData, w_r: np.ndarray, size: int):
    """(F, cone rows shifted by t over ``size`` variables, [G_x 0], w_r/F) in units of F N."""
    unit = force_unit(problem.wrench)
    grasp = problem.grasp
    if any(c.f_max is not None for c in grasp.contacts):  # only f_max carries newtons
        grasp = grasp.derived(("scaled", 1.0, unit), lambda g: g.scaled(1.0, unit))
    zero_A = np.hstack((data.G_x, np.zeros((data.rank, 1))))
    return unit, cone_rows(grasp, size, shift=size - 1), zero_A, w_r / unit


def margin_start(
    problem: ForceProblem, data: GraspData, w_r: np.ndarray
) -> tuple[np.ndarray | None, float, str]:
    """(x, t, the solver's message): max t s.t. G x = w with every block of P(x) ⪰ t I (t ≤ :func:`load_scale`), an SOCP
    posed in units of :func:`force_unit`.

    λ_min(P_i) = μ f_n − ‖(f_t, μ m_n/μ_t)‖ (f_n for FP), so the grasp's cone rows shifted
    by t (:func:`grasp_forces.conic.cone_rows` with ``shift``: the SOC rows
    (μ f_n − t, f_t, μ m_n/μ_t), f_n − t ≥ 0 and f_max − f_n − t ≥ 0) say P(x) ⪰ t I.
    x is None (t NaN) when the SOCP did not solve: no certificate either way.
    """
    m = problem.grasp.m
    size = m + 1
    unit, cones, zero_A, b_eq = _unit_problem(problem, data, w_r, size)
    cap = np.zeros((1, size))
    cap[0, -1] = 1.0
    A, b, cone_list = assemble(
        size, zero_A, b_eq, cones, nonneg_A=cap, nonneg_b=[load_scale(problem.wrench) / unit]
    )
    q = np.zeros(size)
    q[-1] = -1.0
    result = solve_conic(None, q, A, b, cone_list)
    if result.status != "optimal":
        return None, math.nan, result.message
    return unit * result.x[:m], unit * float(result.x[-1]), result.message


def balanced_start(
    problem: ForceProblem, data: GraspData, w_r: np.ndarray, margin: float
) -> np.ndarray | None:
    """x: min tr P(x) s.t. G x = w, every block of P(x) ⪰ t I with t ≥ ``margin``, an SOCP
    posed in units of :func:`force_unit`.

    The most-interior point of :func:`margin_start` can carry forces far larger than the
    optimum's (it buys the last bit of margin at any price in tr P), and the gradient flow
    then needs thousands of steps of size ~‖D‖ to come back; the cheapest point with a
    fixed margin is near the optimum's scale. tr P_i = n_b a (:data:`TRACE_CONSTANTS`),
    a = μ f_n (f_n for FP).
    """
    m = problem.grasp.m
    size = m + 1
    unit, cones, zero_A, b_eq = _unit_problem(problem, data, w_r, size)
    floor = np.zeros((1, size))
    floor[0, -1] = -1.0  # −t + s = −margin, s ≥ 0: t ≥ margin
    A, b, cone_list = assemble(size, zero_A, b_eq, cones, nonneg_A=floor, nonneg_b=[-margin / unit])
    q = np.zeros(size)
    struct = data.struct
    for i, model in enumerate(struct.models):
        q[struct.perm[i, 0]] = TRACE_CONSTANTS[model][0] * struct.sigma[i, 0]
    result = solve_conic(None, q, A, b, cone_list)
    return unit * result.x[:m] if result.status == "optimal" else None


def feasible_start(
    problem: ForceProblem,
    data: GraspData,
    obj: Objective,
    w_r: np.ndarray,
    warm: bool = True,
    squeeze: bool = True,
) -> tuple[np.ndarray | None, str]:
    """(u, how) with P(u) ≻ 0 and G_u u = w, or (None, reason) when none exists.

    ``how`` is ``"warm"``, ``"squeeze"``, ``"balanced"`` or ``"max-margin"``; the reason
    starts with :data:`NO_INTERIOR` when the largest margin t* is below −threshold (a
    certificate that no x is strictly inside, threshold = 1e-9 :func:`load_scale` the accuracy of
    the SOCP), with :data:`THIN_INTERIOR` when |t*| is within it; any other reason (the SOCP
    failed) certifies nothing and gives "error" (:func:`no_start_status`). ``warm=False`` skips the
    warm start, ``squeeze=False`` the squeeze.
    """
    struct = data.struct
    if warm and problem.warm_start is not None:
        projected = data.project(struct.u_from_x(problem.warm_start), w_r)
        if interior(struct, projected, data.f_max_list) is not None:
            return projected, "warm"
    squeezed = squeeze_start(data, obj, w_r) if squeeze else None
    if squeezed is not None:
        return squeezed, "squeeze"
    x, margin, message = margin_start(problem, data, w_r)
    if x is None:  # no certificate: never "infeasible"
        return None, f"the largest-margin SOCP failed ({message}): no start, no verdict"
    threshold = 1e-9 * load_scale(problem.wrench)
    if margin > threshold:
        for candidate, how in (
            (balanced_start(problem, data, w_r, 0.5 * min(margin, 1.0)), "balanced"),
            (x, "max-margin"),
        ):
            if candidate is not None:
                interior_u = data.project(struct.u_from_x(candidate), w_r)
                if interior(struct, interior_u, data.f_max_list) is not None:
                    return interior_u, how
    if margin >= -threshold:
        return (
            None,
            f"{THIN_INTERIOR}: the largest margin inside the cones, {margin:.3g} N, is within the SOCP's accuracy of 0",
        )
    reason = (
        f"{NO_INTERIOR}: no contact forces strictly inside the friction cones (and strictly below f_max) "
        f"produce this wrench (largest margin {margin:.3g} N)"
    )
    if not problem.grasp.force_closure():
        reason += "; the grasp is not force closure"
    return None, reason
