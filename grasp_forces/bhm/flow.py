"""The discrete projected gradient flow (eq. 21): the ``"bhm"`` method (docs/bhm.md, "Step size").

P ← P + α D with D the steepest descent direction of Φ on the constraint set and α from a
line search that keeps P ≻ 0 and decreases Φ. Steepest in one of two metrics: the
paper's Frobenius metric (eq. 18; D its projection of −∇Φ, formed three ways,
:mod:`grasp_forces.bhm.projection`), or the barrier metric ⟨ξ, η⟩_P = tr(P⁻¹ξP⁻¹η), the
Hessian of −log det P, in which the flow's iteration count does not grow with the load
(docs/bhm.md, "The barrier metric").
"""

from __future__ import annotations

import math
import time
from collections import deque

import numpy as np
import scipy.linalg as sla

from grasp_forces.bhm.grasp_data import GraspData
from grasp_forces.bhm.objective import ARMIJO, MIN_STEP, Objective, interior, p_gradient
from grasp_forces.bhm.projection import block_projection, direct_projection
from grasp_forces.bhm.structure import U_DIM
from grasp_forces.problem import BackendResult
from grasp_forces.validation import OptionError, choice

PROJECTIONS = ("reduced", "block", "direct")
#: The metric of the flow: the barrier metric tr(P⁻¹ξP⁻¹η) (default) or the paper's Frobenius one.
METRICS = ("barrier", "frobenius")
#: (n₁, n₂) of −log det P_i = −n₁ log a − n₂ log(a² − ‖v‖²): the block eigenvalues a (FP);
#: a, a ± ‖v‖ (PCWF); a ± ‖v‖, each double (SF) (docs/bhm.md, "Blocks").
LOG_DET_POWERS = {"fp": (1.0, 0.0), "pcwf": (1.0, 1.0), "sf": (0.0, 2.0)}
#: Iterates the line search of the Barzilai–Borwein rule looks back on: a step is accepted
#: when Φ falls, by the Armijo amount, below the largest Φ of the last this-many iterates
#: (Grippo–Lampariello–Lucidi), so BB steps are not cut on ill-conditioned grasps; the
#: doubling rule stays monotone (docs/bhm.md, "Step size").
NONMONOTONE_MEMORY = 10
#: Trial step of the flow's line search: Barzilai–Borwein, or double the last step.
STEP_RULES = ("bb", "doubling")

#: ‖D‖ relative to ‖∇Φ‖ (same metric) at which the flow's decrease is at round-off: √ε.
ROUNDOFF_STATIONARY = math.sqrt(np.finfo(float).eps)
#: ‖D‖/‖∇Φ‖ in the barrier metric below which D is the round-off of ∇Φ: 100 ε. There the flow
#: stops, for at large loads ‖∇Φ‖ (≈ the load) puts that floor above any absolute tol.
ROUNDOFF_DIRECTION = 100.0 * np.finfo(float).eps


def check_flow_options(projection: str, metric: str, step_rule: str) -> None:
    """ValueError (:class:`~grasp_forces.validation.OptionError`) naming a bad flow option.

    ``"block"`` and ``"direct"`` form the Frobenius metric's l × l projector Q (eqs. 20–21),
    so they need ``metric="frobenius"``; ``"reduced"`` serves both metrics.
    """
    choice(projection, "projection", PROJECTIONS)
    choice(metric, "metric", METRICS)
    choice(step_rule, "step", STEP_RULES)
    if metric == "barrier" and projection != "reduced":
        raise OptionError(
            f"projection: {projection!r} forms the Frobenius projection; use metric='frobenius'"
        )


def roundoff_stationary(g, norm2: float, metric) -> tuple[bool, float]:
    """(stationary to working precision, r = ‖D‖/‖∇Φ‖) for the flow's direction D, ‖D‖² = ``norm2``.

    In exact arithmetic d = −R∇Φ satisfies ∇Φᵀd = −‖D‖² (R M R = R), and the Armijo
    decrease α‖D‖² is resolvable while it dominates the round-off of ∇Φᵀd, of order
    ε κ ‖∇Φ‖². So the iterate is optimal to working precision when the relative
    stationarity r = ‖D‖_M / ‖∇Φ‖_{M⁻¹} (both the Frobenius norm of eq. 18) is ≤ √ε.
    Nothing looser: a direction that merely fails to descend with a larger r is reported
    as an error, not as an optimum (docs/bhm.md, "Step size").
    """
    g = np.asarray(g, dtype=float).reshape(-1)
    return _stationarity(norm2, float(g @ (g / np.asarray(metric).reshape(-1))))


def _stationarity(norm2: float, dual2: float) -> tuple[bool, float]:
    """(r ≤ √ε, r) for r = ‖D‖/‖∇Φ‖, given ‖D‖² and ‖∇Φ‖² in the dual metric (:func:`roundoff_stationary`)."""
    r = math.sqrt(norm2 / dual2) if dual2 > 0.0 else 0.0
    return r <= ROUNDOFF_STATIONARY, r


def _slack_curvature(struct, slack) -> np.ndarray:
    """Per contact, Σ 1/(μ s)² over its f_max block s = f_max − a/μ: −log s's curvature in a."""
    extra = np.zeros(struct.k)
    for i, mu, value in zip(struct.slack_list, struct.slack_mu_list, slack):
        extra[i] += 1.0 / (mu * value) ** 2
    return extra


def _orthonormal_basis(v: np.ndarray, size: int) -> np.ndarray:
    """Columns: v/‖v‖ (e₁ when v = 0) and an orthonormal completion in R^size (a Householder reflector)."""
    norm_v = math.sqrt(float(v[:size] @ v[:size]))
    unit = np.zeros(size)
    if norm_v > 0.0:
        unit[:] = v[:size] / norm_v
    else:
        unit[0] = 1.0
    sign = 1.0 if unit[0] >= 0.0 else -1.0
    w = unit.copy()
    w[0] += sign
    H = np.eye(size) - 2.0 * np.outer(w, w) / float(w @ w)  # H e₁ = −sign · unit
    H[:, 0] = unit
    return H


def barrier_metric_factor(struct, state) -> tuple[np.ndarray, np.ndarray]:
    """(L, L⁻¹) per contact, (k, 4, 4) each, with M⁻¹ = L Lᵀ for the barrier metric M in u.

    M_i = ∇²(−log det P_i) + the f_max blocks' −log s = n₂ H + c e₁e₁ᵀ (:data:`LOG_DET_POWERS`),
    H = ∇²(−log q), q = a² − ‖v‖², c = n₁/a² + Σ 1/(μ s)². H⁻¹ = uuᵀ − (q/2)J
    (J = diag(1, −1, −1, −1)) has the eigenvectors (1, ±v̂)/√2 with eigenvalues (a ± ‖v‖)²/2
    and the directions (0, b) ⊥ v with q/2, so its factor is written from a + ‖v‖,
    a − ‖v‖ = q/(a + ‖v‖) and q themselves: the small eigenvalues near the cone boundary
    keep their accuracy where M's or H⁻¹'s entries cancel (a ≈ ‖v‖ ≫ a − ‖v‖ at large
    loads). c is a rank-one downdate of H⁻¹/n₂ (Sherman–Morrison), applied to the factor:
    L = L₀(I − γ y yᵀ), y = L₀ᵀe₁, γ = c/(√(1 + c‖y‖²)(1 + √(1 + c‖y‖²))). FP (n₂ = 0):
    L = 1/√c on a. Pads are zero (docs/bhm.md, "The barrier metric").
    """
    k = struct.k
    L = np.zeros((k, U_DIM, U_DIM))
    L_inv = np.zeros((k, U_DIM, U_DIM))
    curvature = _slack_curvature(struct, state[3])
    for i, (model, row, s, q) in enumerate(zip(struct.models, state[0], state[1], state[2])):
        a = row[0]
        n1, n2 = LOG_DET_POWERS[model]
        c = n1 / (a * a) + curvature[i]
        if n2 == 0.0:
            L[i, 0, 0], L_inv[i, 0, 0] = 1.0 / math.sqrt(c), math.sqrt(c)
            continue
        size = 2 if model == "pcwf" else 3
        r = math.sqrt(s)
        basis = np.zeros((U_DIM, U_DIM))
        frame = _orthonormal_basis(np.array(row[1:]), size)
        basis[0, :2] = 1.0 / math.sqrt(2.0)
        basis[1 : 1 + size, 0] = frame[:, 0] / math.sqrt(2.0)
        basis[1 : 1 + size, 1] = -frame[:, 0] / math.sqrt(2.0)
        basis[1 : 1 + size, 2 : 1 + size] = frame[:, 1:]
        sigma = np.zeros(U_DIM)
        sigma[0], sigma[1] = (a + r) / math.sqrt(2.0), q / ((a + r) * math.sqrt(2.0))
        sigma[2 : 1 + size] = math.sqrt(0.5 * q)
        sigma /= math.sqrt(n2)
        base = basis * sigma  # L₀ = B diag(σ), B orthonormal on the real coordinates
        y = base[0].copy()
        x = c * float(y @ y)
        root = math.sqrt(1.0 + x)
        gamma = c / (root * (1.0 + root))
        L[i] = base - gamma * np.outer(base @ y, y)
        # (I − γ y yᵀ)⁻¹ = I + γ/(1 − γ‖y‖²) y yᵀ, and L₀⁻¹ = diag(1/σ) Bᵀ on the real coordinates
        inverse_sigma = np.divide(1.0, sigma, out=np.zeros(U_DIM), where=sigma > 0.0)
        base_inv = inverse_sigma[:, None] * basis.T
        L_inv[i] = base_inv + (gamma / (1.0 - gamma * float(y @ y))) * np.outer(y, y @ base_inv)
    return L, L_inv


def barrier_direction(struct, L: np.ndarray, g: np.ndarray, G_u: np.ndarray):
    """(d, ‖d‖²_M, ‖∇Φ‖²_{M⁻¹}): steepest descent of Φ on {G_u d = 0} in the barrier metric M.

    d = −M⁻¹(∇Φ − G_uᵀλ) with λ the multipliers of G_u d = 0. With M⁻¹ = L Lᵀ per contact
    (:func:`barrier_metric_factor`) and A = Lᵀ G_uᵀ = Q R, Lᵀ(∇Φ − G_uᵀλ) is the part of
    Lᵀ∇Φ orthogonal to range(A). λ = R⁻¹Qᵀ Lᵀ∇Φ is formed first and ∇Φ − G_uᵀλ then
    projected again: near the optimum ∇Φ ≈ G_uᵀλ, and projecting Lᵀ∇Φ itself would leave
    an error of ε ‖L‖² ‖∇Φ‖ in G_u d, which at 1e9 N moves the wrench by 1e2 N a step.
    """
    k = struct.k
    gradient = np.asarray(g).reshape(k, U_DIM)
    A = np.einsum("kjl,rkj->klr", L, G_u.reshape(-1, k, U_DIM)).reshape(k * U_DIM, -1)
    Q, R = np.linalg.qr(A)
    full = np.einsum("kjl,kj->kl", L, gradient).reshape(-1)
    multipliers = sla.solve_triangular(R, Q.T @ full)
    reduced = gradient - (G_u.T @ multipliers).reshape(k, U_DIM)
    h = np.einsum("kjl,kj->kl", L, reduced).reshape(-1)
    h -= Q @ (Q.T @ h)
    d = -np.einsum("kjl,kl->kj", L, h.reshape(k, U_DIM))
    return d, float(h @ h), float(full @ full)


def gradient_flow(
    data: GraspData,
    obj: Objective,
    u: np.ndarray,
    projection: str,
    step_rule: str,
    tol: float,
    max_iter: int,
    history: dict | None,
    deadline: float = math.inf,
    metric: str = "barrier",
) -> BackendResult:
    """The discrete flow (21): P ← P + α D, D the steepest descent direction of Φ on the constraint set.

    ``metric="frobenius"``: the paper's D = unvec(Q vec(P⁻¹W_iP⁻¹ − W_p)), Q formed by
    ``projection``; ``"barrier"``: D steepest in tr(P⁻¹ξP⁻¹η) (:func:`barrier_direction`;
    ``projection`` must be ``"reduced"``, the force-coordinate form both metrics share).
    The trial α is the Barzilai–Borwein step ⟨s, s⟩/⟨s, y⟩ (s = P_k − P_{k−1}, y the change
    of the gradient, ⟨s, s⟩ in the flow's metric) for ``step_rule="bb"``, or twice the
    previous step for ``"doubling"``; it then halves until P + αD ≻ 0 and
    Φ(P + αD) ≤ Φ_ref − 10⁻⁴ α ‖D‖², so every step keeps P ≻ 0 and decreases Φ below
    Φ_ref (:data:`NONMONOTONE_MEMORY`). Stops when ‖D‖ ≤ tol · max(1, ‖∇Φ‖) (both norms in
    the flow's metric), or, when the step underflows (α‖D‖ < 10⁻¹⁴ (1 + max|u|): no
    representable move decreases Φ), with "optimal" if the point is stationary to working precision
    (:func:`roundoff_stationary`) and "error" otherwise; that stop stores its ratio
    ‖D‖/‖∇Φ‖ as ``info["stationarity"]``. ``deadline`` (a ``time.perf_counter()``
    value): status ``"time_limit"`` with the last iterate once it has passed.
    """
    struct = data.struct
    k = struct.k
    frobenius = metric == "frobenius"
    if projection == "reduced":
        R = data.reduced_projection if frobenius else None
    else:
        Q = (direct_projection if projection == "direct" else block_projection)(struct, data.G_x)
    f_max = data.f_max_list
    state = interior(struct, u, f_max)
    phi = obj.value_at(u, state)
    alpha = 1.0
    weights = struct.metric
    weights_flat = weights.reshape(-1)
    u_prev, d_prev = u, np.zeros_like(u)  # read from the second iteration on
    g_prev = np.zeros(u.size)
    # Φ(u_j) − Φ(u_start) of the last NONMONOTONE_MEMORY iterates, summed from difference-form
    # changes, so the reference level of the line search carries no cancellation error.
    levels: deque[float] = deque([0.0], maxlen=NONMONOTONE_MEMORY if step_rule == "bb" else 1)
    level = 0.0
    for iteration in range(1, max_iter + 1):
        g, _ = obj.derivatives(u, state, hessian=False)
        gradient = np.asarray(g)
        if not frobenius:
            L, L_inv = barrier_metric_factor(struct, state)
            d, norm2, dual2 = barrier_direction(struct, L, gradient, data.G_u)
        elif projection == "reduced":
            d = -(R @ gradient).reshape(k, U_DIM)
            norm2 = float((d * d * weights).sum())
        else:
            x = struct.x_from_u(u)
            D = Q @ p_gradient(struct, obj.weights, x, data.f_max).reshape(-1, order="F")
            norm2 = float(D @ D)
            d = struct.u_from_x(struct.X @ D)
        if frobenius:
            dual2 = float(gradient @ (gradient / weights_flat))
        # Frobenius: ‖D‖ relative to ‖∇Φ‖ (same metric) once ‖∇Φ‖ > 1: the round-off of the
        # computed D grows with ‖∇Φ‖, and an absolute test below it is never met (docs/bhm.md,
        # "Step size"). Barrier: ‖D‖ itself is relative to P; the test is absolute, or D at the
        # round-off of ∇Φ (docs/bhm.md, "The barrier metric").
        size = math.sqrt(dual2)
        if math.sqrt(norm2) <= (tol * max(1.0, size) if frobenius else tol):
            return data.result(
                u,
                phi,
                "optimal",
                f"‖D‖ = {math.sqrt(norm2):.2e} (‖∇Φ‖ = {size:.3g}, {metric} metric)",
                iteration - 1,
            )
        if not frobenius and math.sqrt(norm2) <= ROUNDOFF_DIRECTION * size:
            r = math.sqrt(norm2) / size
            message = f"‖D‖ = {math.sqrt(norm2):.2e}, at round-off (‖D‖/‖∇Φ‖ = {r:.1e} ≤ 100 ε)"
            result = data.result(u, phi, "optimal", message, iteration - 1)
            result.info["stationarity"] = r
            return result
        if step_rule == "bb" and iteration > 1:
            s_vec = u - u_prev
            if frobenius:
                sy = float((s_vec * (d_prev - d) * weights).sum())
                ss = float((s_vec * s_vec * weights).sum())
            else:
                sy = float(s_vec.reshape(-1) @ (gradient - g_prev))
                z = np.einsum("kjl,kl->kj", L_inv, s_vec)
                ss = float((z * z).sum())  # ‖s‖²_M = ‖L⁻¹s‖²
            alpha = ss / sy if sy > 0 else 2.0 * alpha
        else:
            alpha *= 2.0
        u_prev, d_prev, g_prev = u, d, gradient
        # α relative to the step that would move P by its own size: near a wall ‖D‖ is huge
        # and the accepted α tiny, though the move α‖D‖ is still far above round-off. The
        # barrier metric's ‖D‖ is itself relative (‖P^{-1/2} D P^{-1/2}‖_F), block by block.
        step_scale = math.sqrt(norm2) / (1.0 + float(np.abs(u).max()) if frobenius else 1.0)
        allowance = max(levels) - level  # ≥ 0: how far Φ may rise above its current value
        while True:
            trial = u + alpha * d
            trial_state = interior(struct, trial, f_max)
            if trial_state is not None:
                change = obj.change(u, state, trial, trial_state)
                if change <= allowance - ARMIJO * alpha * norm2:
                    break
            alpha *= 0.5
            if alpha * step_scale < MIN_STEP:
                # No resolvable decrease left: optimal if that is round-off (see roundoff_stationary).
                stationary, r = _stationarity(norm2, dual2)
                if stationary:
                    message = (
                        f"‖D‖ = {math.sqrt(norm2):.2e}, at round-off (‖D‖/‖∇Φ‖ = {r:.1e} ≤ √ε)"
                    )
                    result = data.result(u, phi, "optimal", message, iteration - 1)
                else:
                    message = f"step size underflow at ‖D‖ = {math.sqrt(norm2):.3g} (‖D‖/‖∇Φ‖ = {r:.1e} > √ε)"
                    result = data.result(u, phi, "error", message, iteration)
                result.info["stationarity"] = r
                return result
        u, state = trial, trial_state
        level += change
        levels.append(level)
        phi = obj.value_at(u, state)
        if history is not None:
            history["objective"].append(phi)
            history["step_norm"].append(math.sqrt(norm2))
            history["step"].append(alpha)
            history["x"].append(struct.x_from_u(u))
        if time.perf_counter() > deadline:
            message = (
                f"time limit reached after {iteration} iterations (‖D‖ = {math.sqrt(norm2):.2e})"
            )
            return data.result(u, phi, "time_limit", message, iteration)
    return data.result(u, phi, "max_iter", f"no convergence in {max_iter} iterations", max_iter)
