"""``"bhm"`` and ``"bhm-newton"``: the paper's Grasping Force Generator (Section 3).

Both minimise Φ(P) = tr(W_p P + W_i P⁻¹) (eq. 17, objective ``"bhm"``) over
P = blockdiag(P_i(x_i), f_max − f_n) ≻ 0 with G x = w (:mod:`grasp_forces.bhm`):

* ``"bhm"``: the discrete projected gradient flow (21) with Armijo steps that keep
  P ≻ 0, and the projection formed one of three ways (``projection``): ``"direct"``
  (eq. 20, general inverse), ``"block"`` (A₁₁⁻¹ offline, 6 × 6 Schur complement
  online) or ``"reduced"`` (in the m force coordinates; the default, the fastest);
* ``"bhm-newton"``: damped Newton on Φ restricted to {G x = w}, KKT system with G.

Both start from a feasible P₀ ≻ 0: the warm start projected onto G x = w when it stays
inside the cones, else the least-norm solution plus internal (squeezing) forces
(notes §4), else the most-interior point of an SOCP; "infeasible" when no contact
forces strictly inside the cones produce the wrench. Offline data (per contact-model
structure) and per-grasp data are cached, so a warm-started tick costs a few small
vector operations and one small LAPACK solve.
"""

from __future__ import annotations

import math
import weakref
from functools import cached_property

import numpy as np
from scipy.linalg import lapack

from grasp_forces._validate import boolean, choice, norm, positive_int, tolerance
from grasp_forces.bhm import U_DIM, block_projection, direct_projection, reduced_projection, structure
from grasp_forces.bhm_objective import Weights, interior, objective, p_gradient
from grasp_forces.conic import assemble, cone_rows, solve_conic
from grasp_forces.problem import BackendResult, ForceProblem
from grasp_forces.registry import register_method

PROJECTIONS = ("reduced", "block", "direct")
#: Trial step of the flow's line search: Barzilai–Borwein, or double the last step (notes §4).
STEP_RULES = ("bb", "doubling")

#: Armijo constant of both line searches (notes §4), and the smallest step tried.
ARMIJO = 1e-4
MIN_STEP = 1e-14
#: ‖D‖ relative to ‖∇Φ‖ (same metric) at which the flow's decrease is at round-off: √ε.
ROUNDOFF_STATIONARY = math.sqrt(np.finfo(float).eps)


def roundoff_stationary(g, norm2: float, metric) -> tuple[bool, float]:
    """(stationary to working precision, r = ‖D‖/‖∇Φ‖) for the flow's direction D, ‖D‖² = ``norm2``.

    In exact arithmetic d = −R∇Φ satisfies ∇Φᵀd = −‖D‖² (R M R = R), and the Armijo
    decrease α‖D‖² is resolvable while it dominates the round-off of ∇Φᵀd, of order
    ε κ ‖∇Φ‖². So the iterate is optimal to working precision when the relative
    stationarity r = ‖D‖_M / ‖∇Φ‖_{M⁻¹} (both the Frobenius norm of eq. 18) is ≤ √ε.
    Nothing looser: the sim's near-antipodal case (tests/grasp_forces/
    test_gf_bhm_roundoff.py) stops at r = 4.3e-9, and a direction that merely fails to
    descend with a larger r is reported as an error, not as an optimum.
    """
    g = np.asarray(g, dtype=float).reshape(-1)
    full = float(g @ (g / np.asarray(metric).reshape(-1)))
    r = math.sqrt(norm2 / full) if full > 0.0 else 0.0
    return r <= ROUNDOFF_STATIONARY, r



class GraspData:
    """Per-grasp data: the structure, G in u-coordinates with dependent rows dropped, and the KKT layout.

    The rank is the grasp's own (:attr:`grasp_forces.Grasp.rank`, the package's one rank
    rule). At rank 6 nothing is rotated (no SVD); below it, the rows are reduced to the r
    independent combinations U_rᵀ G, U_r from the grasp's cached SVD of G (G_u has the
    same range: its columns are G's, scaled, plus zero pads). The wrench reaching the
    backend is already in range(G) (:func:`grasp_forces.solve` projects it or answers
    "infeasible"), so U_rᵀ loses nothing. The pseudo-inverse, needed only for the
    feasible start, is computed on first use.
    """

    def __init__(self, grasp):
        self.struct = struct = structure(grasp.contacts)
        self.f_max_list = [grasp.contacts[i].f_max for i in struct.slack_list]
        self.f_max = np.array(self.f_max_list, dtype=float)
        G = grasp._grasp_map
        G_u = struct.u_columns(G)
        self.rank = r = grasp.rank
        if r == 6:
            self.U_r = None  # no rotation: w_r = w
            self.G_x, self.G_u = G, G_u
        else:
            self.U_r = grasp._svd[0][:, :r].T.copy()
            self.G_x = self.U_r @ G
            self.G_u = self.U_r @ G_u
        self.kkt, self.h_index = struct.kkt_layout(r)
        self.kkt = self.kkt.copy()
        size = U_DIM * struct.k
        self.kkt[:size, size:] = self.G_u.T
        self.kkt[size:, :size] = self.G_u
        self.default_objective = None

    @cached_property
    def pinv(self) -> np.ndarray:
        """G_u⁺ (of the reduced rows): the least-norm corrections of the feasible start."""
        return np.linalg.pinv(self.G_u)

    @cached_property
    def reduced_projection(self) -> np.ndarray:
        """R of the ``"reduced"`` flow (:func:`grasp_forces.bhm.reduced_projection`): per grasp, read-only."""
        R = reduced_projection(self.struct, self.G_u)
        R.setflags(write=False)
        return R

    def objective(self, W_p, W_i):
        """The evaluation of Φ: cached per structure and f_max for the default weights."""
        if W_p is None and W_i is None:
            found = self.default_objective
            if found is None:
                key = (self.struct.key, tuple(self.f_max_list))
                found = _DEFAULT_OBJECTIVES.get(key)
                if found is None:
                    found = _DEFAULT_OBJECTIVES[key] = objective(self.struct, Weights(self.struct), self.f_max)
                self.default_objective = found
            return found
        return objective(self.struct, Weights(self.struct, W_p, W_i), self.f_max)

    def reduce(self, wrench: np.ndarray) -> np.ndarray:
        """w_r = U_rᵀ w, the wrench in the independent rows (w itself at rank 6)."""
        return wrench if self.U_r is None else self.U_r @ wrench


_GRASP_DATA: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
_DEFAULT_OBJECTIVES: dict = {}


def grasp_data(grasp) -> GraspData:
    """The cached :class:`GraspData` of a grasp (computed on first use, dropped with the grasp)."""
    data = _GRASP_DATA.get(grasp)
    if data is None:
        data = _GRASP_DATA[grasp] = GraspData(grasp)
    return data


# --- the feasible start (notes §4, "Feasible P₀") ------------------------------------
def _squeeze_start(data: GraspData, obj, w_r: np.ndarray):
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


def _margin_start(problem: ForceProblem, data: GraspData, w_r: np.ndarray):
    """(x, t): max t s.t. G x = w with every block of P(x) ⪰ t I (t ≤ 1 + ‖w‖), an SOCP.

    λ_min(P_i) = μ f_n − ‖(f_t, μ m_n/μ_t)‖ (f_n for FP), so the grasp's cone rows shifted
    by t (:func:`grasp_forces.conic.cone_rows` with ``shift``: the SOC rows
    (μ f_n − t, f_t, μ m_n/μ_t), f_n − t ≥ 0 and f_max − f_n − t ≥ 0) say P(x) ⪰ t I.
    """
    grasp = problem.grasp
    m = grasp.m
    size = m + 1
    cap = np.zeros((1, size))
    cap[0, -1] = 1.0
    zero_A = np.hstack((data.G_x, np.zeros((data.rank, 1))))
    A, b, cones = assemble(
        size, zero_A, w_r, cone_rows(grasp, size, shift=m), nonneg_A=cap, nonneg_b=[1.0 + norm(problem.wrench)]
    )
    q = np.zeros(size)
    q[-1] = -1.0
    result = solve_conic(None, q, A, b, cones)
    if result.status != "optimal":
        return None, -math.inf
    return result.x[:m], float(result.x[-1])


def project(data: GraspData, u: np.ndarray, w_r: np.ndarray) -> np.ndarray:
    """u + G_u⁺(w_r − G_u u): the least-norm correction onto G_u u = w_r."""
    return u + (data.pinv @ (w_r - data.G_u @ u.reshape(-1))).reshape(u.shape)


def feasible_start(problem: ForceProblem, data: GraspData, obj, w_r: np.ndarray, warm: bool = True):
    """(u, how) with P(u) ≻ 0 and G_u u = w, or (None, reason) when none exists.

    ``warm=False`` skips the warm start (a previous x that failed as a start).
    """
    struct = data.struct
    if warm and problem.warm_start is not None:
        u = project(data, struct.u_from_x(problem.warm_start), w_r)
        if interior(struct, u, data.f_max_list) is not None:
            return u, "warm"
    u = _squeeze_start(data, obj, w_r)
    if u is not None:
        return u, "squeeze"
    x, margin = _margin_start(problem, data, w_r)
    if margin > 1e-9 * (1.0 + norm(problem.wrench)):
        u = project(data, struct.u_from_x(x), w_r)
        if interior(struct, u, data.f_max_list) is not None:
            return u, "max-margin"
    reason = (
        "no contact forces strictly inside the friction cones (and below f_max) produce this wrench "
        f"(largest margin {margin:.3g} N)"
    )
    if not problem.grasp.force_closure():
        reason += "; the grasp is not force closure"
    return None, reason


# --- the two methods ------------------------------------------------------------------
def _check_options(tol, max_iter, history) -> tuple[float, int]:
    boolean(history, "history")
    return tolerance(tol), positive_int(max_iter, "max_iter")


def _infeasible(problem: ForceProblem, reason: str) -> BackendResult:
    return BackendResult(np.full(problem.grasp.m, np.nan), "infeasible", reason)


def _result(data, u, phi, status, message, iterations, how, history) -> BackendResult:
    info = {"start": how}
    if status == "infeasible":
        return BackendResult(np.full(data.struct.m, np.nan), status, message, iterations, info=info)
    if history is not None:
        info["history"] = {key: np.array(values) for key, values in history.items()}
    return BackendResult(
        data.struct.x_from_u(u), status, message, iterations, objective=phi, info=info
    )


def newton(data: GraspData, obj, u: np.ndarray, state, w_r: np.ndarray, tol: float, max_iter: int, history, restart=None):
    """Damped Newton on Φ with G_u u = w_r: (u, Φ, status, message, iterations).

    Each step solves the KKT system [[H, G_uᵀ], [G_u, 0]] [d; λ] = [−∇Φ; w_r − G_u u]
    (H block diagonal, closed form per contact) with one LAPACK call; the step length
    halves until P ≻ 0 and Armijo holds. Stops after a full step whose Newton
    decrement λ² = −∇Φᵀd satisfies λ²/2 ≤ tol (1 + |Φ|); by quadratic convergence the
    returned point is then far more accurate than tol.

    ``state`` is :func:`interior` of u. ``restart`` given: u is a warm start that need not satisfy G_u u = w_r (the previous
    tick's optimum). The first step is then the infeasible-start Newton step — the
    first-order update of the optimum for the new wrench — taken in full if it stays
    inside the cones; otherwise ``restart()`` supplies a feasible start.
    """
    struct = data.struct
    size = U_DIM * struct.k
    f_max = data.f_max_list
    phi = obj.value_at(u, state)
    kkt_flat, h_index, G_u, n_kkt = data.kkt.reshape(-1), data.h_index, data.G_u, size + data.rank
    for iteration in range(1, max_iter + 1):
        g, H = obj.derivatives(u, state)
        # One conversion of the Python numbers: [rhs = (∇Φ, G_u u − w_r); Hessian blocks].
        values = np.array(g + (G_u.dot(u.reshape(-1)) - w_r).tolist() + H)
        rhs = values[:n_kkt]
        K = kkt_flat.copy()
        K[h_index] = values[n_kkt:]
        # K is symmetric: its transpose is the same matrix, already in LAPACK's column order.
        _, _, solution, info = lapack.dgesv(K.reshape(n_kkt, n_kkt).T, rhs, overwrite_a=1)
        if info != 0:
            return u, obj.value_at(u, state), "error", f"singular KKT system (LAPACK info {info})", iteration
        d = solution[:size].reshape(struct.k, U_DIM)  # minus the Newton step
        decrement = float(rhs[:size].dot(solution[:size]))
        if restart is not None:  # the infeasible-start step: in full, or replaced by a feasible start
            step, converged = 1.0, False
            trial = u - d
            trial_state = interior(struct, trial, f_max)
            if trial_state is None:
                trial, how = restart()
                if trial is None:
                    return u, math.nan, "infeasible", how, iteration
                trial_state = interior(struct, trial, f_max)
            restart = None
        else:
            converged = 0.5 * decrement <= tol * (1.0 + abs(phi))
            step = 1.0
            while True:
                trial = u - step * d
                trial_state = interior(struct, trial, f_max)
                if trial_state is not None and (
                    converged or obj.change(u, state, trial, trial_state) <= -ARMIJO * step * decrement
                ):
                    break
                step *= 0.5
                if step < MIN_STEP:
                    message = f"line search failed at Newton decrement {decrement:.3g}"
                    return u, obj.value_at(u, state), "error", message, iteration
        u, state = trial, trial_state
        if history is not None or converged:
            phi = obj.value_at(u, state)
        if history is not None:
            history["objective"].append(phi)
            history["decrement"].append(decrement)
            history["step"].append(step)
            history["x"].append(struct.x_from_u(u))
        if converged:
            return u, phi, "optimal", f"Newton decrement {decrement:.2e}", iteration
    return u, obj.value_at(u, state), "max_iter", f"no convergence in {max_iter} Newton iterations", max_iter


def gradient_flow(
    data: GraspData, obj, u: np.ndarray, projection: str, step_rule: str, tol: float, max_iter: int, history, info=None
):
    """The discrete flow (21): P ← P + α D, D = unvec(Q vec(P⁻¹W_iP⁻¹ − W_p)).

    The trial α is the Barzilai–Borwein step ⟨s, s⟩/⟨s, y⟩ (s = P_k − P_{k−1},
    y = D_{k−1} − D_k, Frobenius metric) for ``step_rule="bb"``, or twice the previous
    step for ``"doubling"`` (notes §4); it then halves until P + αD ≻ 0 and
    Φ(P + αD) ≤ Φ(P) − 10⁻⁴ α ‖D‖²_F, so every step keeps P ≻ 0 and decreases Φ.
    Stops when ‖D‖_F ≤ tol, or, when the step underflows because no decrease is left to
    resolve, with "optimal" if the point is stationary to working precision
    (:func:`roundoff_stationary`) and "error" otherwise; that stop stores its ratio
    ‖D‖/‖∇Φ‖ as ``info["stationarity"]`` (``info``, a dict, when given).
    """
    struct = data.struct
    k = struct.k
    if projection == "reduced":
        R = data.reduced_projection
    else:
        Q = (direct_projection if projection == "direct" else block_projection)(struct, data.G_x)
    f_max = data.f_max_list
    state = interior(struct, u, f_max)
    phi = obj.value_at(u, state)
    alpha = 1.0
    metric = struct.metric
    for iteration in range(1, max_iter + 1):
        if projection == "reduced":
            g, _ = obj.derivatives(u, state, hessian=False)
            d = -(R @ np.asarray(g)).reshape(k, U_DIM)
            norm2 = float((d * d * metric).sum())
        else:
            x = struct.x_from_u(u)
            D = Q @ p_gradient(struct, obj.weights, x, data.f_max).reshape(-1, order="F")
            norm2 = float(D @ D)
            d = struct.u_from_x(struct.X @ D)
        if math.sqrt(norm2) <= tol:
            return u, phi, "optimal", f"‖D‖_F = {math.sqrt(norm2):.2e}", iteration - 1
        if step_rule == "bb" and iteration > 1:
            s_vec = u - u_prev
            y_vec = d_prev - d
            sy = float((s_vec * y_vec * metric).sum())
            alpha = float((s_vec * s_vec * metric).sum()) / sy if sy > 0 else 2.0 * alpha
        else:
            alpha *= 2.0
        u_prev, d_prev = u, d
        while True:
            trial = u + alpha * d
            trial_state = interior(struct, trial, f_max)
            if trial_state is not None and obj.change(u, state, trial, trial_state) <= -ARMIJO * alpha * norm2:
                break
            alpha *= 0.5
            if alpha < MIN_STEP:
                # No resolvable decrease left: optimal if that is round-off (see roundoff_stationary).
                if projection == "reduced":
                    gradient = g
                else:
                    gradient, _ = obj.derivatives(u, state, hessian=False)
                stationary, r = roundoff_stationary(gradient, norm2, metric)
                if info is not None:
                    info["stationarity"] = r
                if stationary:
                    message = f"‖D‖_F = {math.sqrt(norm2):.2e}, at round-off (‖D‖/‖∇Φ‖ = {r:.1e} ≤ √ε)"
                    return u, phi, "optimal", message, iteration - 1
                message = f"step size underflow at ‖D‖_F = {math.sqrt(norm2):.3g} (‖D‖/‖∇Φ‖ = {r:.1e} > √ε)"
                return u, phi, "error", message, iteration
        u, state = trial, trial_state
        phi = obj.value_at(u, state)
        if history is not None:
            history["objective"].append(phi)
            history["step_norm"].append(math.sqrt(norm2))
            history["step"].append(alpha)
            history["x"].append(struct.x_from_u(u))
    return u, phi, "max_iter", f"no convergence in {max_iter} iterations", max_iter


def _history(obj, u, keys):
    return {"objective": [obj.value(u)], keys: [math.nan], "step": [math.nan], "x": [obj.struct.x_from_u(u)]}


def _bhm_method(name: str, description: str):
    """The registration shared by ``"bhm"`` and ``"bhm-newton"``: models, objective, warm start."""
    return register_method(
        name, models={"fp", "pcwf", "sf"}, objectives=("bhm",), warm_start=True, description=description
    )


def _setup(problem: ForceProblem, W_p, W_i, tol, max_iter, history):
    """The options both methods share, checked, and the per-grasp data: (data, objective, U_rᵀw, tol, max_iter)."""
    tol, max_iter = _check_options(tol, max_iter, history)
    data = grasp_data(problem.grasp)
    return data, data.objective(W_p, W_i), data.reduce(problem.wrench), tol, max_iter


@_bhm_method("bhm", "Buss–Hashimoto–Moore projected gradient flow on P ≻ 0 (paper eq. 21)")
def solve_bhm(
    problem: ForceProblem,
    *,
    W_p=None,
    W_i=None,
    projection: str = "reduced",
    step: str = "bb",
    tol: float = 1e-9,
    max_iter: int = 20000,
    history: bool = False,
) -> BackendResult:
    """The gradient flow (21); ``projection`` ``"reduced"`` (default), ``"block"`` or ``"direct"``, ``step`` rule ``"bb"`` or ``"doubling"``."""
    choice(projection, "projection", PROJECTIONS)
    choice(step, "step", STEP_RULES)
    data, obj, w_r, tol, max_iter = _setup(problem, W_p, W_i, tol, max_iter, history)
    u, how = feasible_start(problem, data, obj, w_r)
    if u is None:
        return _infeasible(problem, how)
    record = _history(obj, u, "step_norm") if history else None
    info = {"projection": projection}
    result = _result(data, *gradient_flow(data, obj, u, projection, step, tol, max_iter, record, info), how, record)
    result.info.update(info)
    return result


@_bhm_method("bhm-newton", "Newton's method on the BHM objective Φ restricted to G x = w")
def solve_bhm_newton(
    problem: ForceProblem,
    *,
    W_p=None,
    W_i=None,
    tol: float = 1e-8,
    max_iter: int = 50,
    history: bool = False,
) -> BackendResult:
    """Damped Newton on Φ(P(x)) with G x = w; warm-started, a few iterations per tick."""
    data, obj, w_r, tol, max_iter = _setup(problem, W_p, W_i, tol, max_iter, history)
    restart = None
    u = None if problem.warm_start is None else data.struct.u_from_x(problem.warm_start)
    state = None if u is None else interior(data.struct, u, data.f_max_list)
    if state is not None:
        how = "warm"
        restart = lambda: feasible_start(problem, data, obj, w_r)  # noqa: E731
    else:
        u, how = feasible_start(problem, data, obj, w_r)
        if u is None:
            return _infeasible(problem, how)
        state = interior(data.struct, u, data.f_max_list)
    record = _history(obj, u, "decrement") if history else None
    return _result(data, *newton(data, obj, u, state, w_r, tol, max_iter, record, restart), how, record)
