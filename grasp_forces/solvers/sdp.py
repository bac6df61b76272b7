"""``"sdp"``: the friction cones as linear matrix inequalities P_i(x_i) ⪰ 0, solved as SDPs.

The same blocks as BHM (:func:`grasp_forces.bhm.structure.block_basis`: eq. 13, the SF
block of docs/bhm.md, 1 × 1 blocks f_n for FP and f_max − f_n for limits), so this is an exact,
independent reference for ``"bhm"`` and ``"bhm-newton"``:

* ``objective="bhm"``: Φ = Σ tr(W_p,i P_i) + tr(W_i,i P_i⁻¹) (eq. 17) exactly, the
  inverse through the Schur-complement LMI [[P_i, R_i], [R_i, Y_i]] ⪰ 0 with
  R_i = W_i,i^{1/2}, so Y_i ⪰ R_i P_i⁻¹ R_i and min tr Y_i = tr(W_i,i P_i⁻¹);
* ``objective="min_normal"``: Σ f_n subject to P_i ⪰ 0 — the SOCP's problem as an LMI.

:func:`lmi_force_feasibility` is the LMI force-closure / force-feasibility test in
the manner of Han, Trinkle & Li (IEEE T-RA 16(6), 2000).

Each problem is an :class:`LMIProgram` — min qᵀz s.t. E z = e and affine symmetric
blocks C + Σ_j z_j A_j ⪰ 0 — handed straight to Clarabel (default; PSD triangle cones)
or SCS (``solver="SCS"``), no modelling layer in between (docs/bhm.md, "The SDP").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from grasp_forces.bhm.objective import Weights
from grasp_forces.bhm.start import NO_INTERIOR, force_unit
from grasp_forces.bhm.structure import block_basis, structure
from grasp_forces.conic import meets_tolerances, solve_conic
from grasp_forces.grasp import Grasp
from grasp_forces.problem import CHECK_TOL, BackendResult, ForceProblem
from grasp_forces.registry import register_method
from grasp_forces.scaling import problem_scaling
from grasp_forces.validation import OptionError, choice, finite_vector, tolerance

SOLVERS = ("CLARABEL", "SCS")
#: Clarabel's last iterate, where it stops short of "Solved", is accepted with its duality gap
#: and dual residual within this multiple of ``tol`` (docs/bhm.md, "The SDP").
REDUCED_TOL = 10.0
#: Default ``tol`` per objective: Φ's optimum sits in a flat valley, where Clarabel's x at
#: 1e-8 is off by up to 2e-4 relative (random 2–8-contact grasps), at 1e-9 by 1e-5; Σ f_n is
#: met on every instance at 1e-8, at 1e-9 not (docs/bhm.md, "The SDP").
DEFAULT_TOL = {"bhm": 1e-9, "min_normal": 1e-8}
#: An SDP answer's Φ(x), at an x moved onto G x = w, must lie within PHI_TOL (1 + |Φ|) of the
#: dual bound, a tenth of CHECK_TOL: the bound's own error reached 1.4e-6 relative (docs/bhm.md,
#: "Units of Φ's SDP").
PHI_TOL = 1e-7


@dataclass
class LMIProgram:
    """min qᵀz s.t. E z = e and C_b + Σ_j z_j A_bj ⪰ 0 for every block b (z: ``n`` variables).

    A block is (C, {j: A_j}) with symmetric C and A_j; 1 × 1 blocks are scalar inequalities.
    """

    n: int
    q: np.ndarray
    E: np.ndarray
    e: np.ndarray
    blocks: list[tuple[np.ndarray, dict[int, np.ndarray]]] = field(default_factory=list)

    def add(self, constant: np.ndarray, terms: dict[int, np.ndarray]) -> None:
        self.blocks.append((np.atleast_2d(constant), terms))


def svec_indices(size: int, triangle: str) -> tuple[np.ndarray, np.ndarray]:
    """(rows, cols) of the svec of a size × size symmetric matrix, off-diagonals to carry √2.

    ``"upper"``: the upper triangle column by column (Clarabel's PSD triangle cone);
    ``"lower"``: the lower triangle column by column (SCS).
    """
    if triangle == "upper":
        pairs = [(i, j) for j in range(size) for i in range(j + 1)]
    else:
        pairs = [(i, j) for j in range(size) for i in range(j, size)]
    rows, cols = np.array(pairs, dtype=int).T
    return rows, cols


def conic_form(program: LMIProgram, triangle: str):
    """(A, b, zero rows, non-negative rows, PSD sizes): A z + s = b with s = (0, 1 × 1 blocks, svec blocks).

    s = svec(C + Σ z_j A_j) = b − A z, so b = svec C and column j of A is −svec A_j.
    """
    scalar = [block for block in program.blocks if block[0].shape == (1, 1)]
    matrix = [block for block in program.blocks if block[0].shape != (1, 1)]
    rows, b = [program.E], [program.e]
    for C, terms in scalar + matrix:
        size = C.shape[0]
        i, j = svec_indices(size, triangle)
        scale = np.where(i == j, 1.0, np.sqrt(2.0))
        A = np.zeros((len(i), program.n))
        for var, coefficient in terms.items():
            A[:, var] = -scale * coefficient[i, j]
        rows.append(A)
        b.append(scale * C[i, j])
    sizes = [C.shape[0] for C, _ in matrix]
    return sp.csc_matrix(np.vstack(rows)), np.concatenate(b), len(program.e), len(scalar), sizes


def _run(program: LMIProgram, solver: str, tol: float, max_iter: int, verbose: bool):
    """(z, status, message, iterations, (primal, dual) objective) of ``program`` with ``solver``.

    Clarabel's last iterate is accepted as optimal, whatever status Clarabel ended with,
    when its duality gap and dual residual meet ``tol`` and its primal residual the
    acceptance tolerance :data:`~grasp_forces.problem.CHECK_TOL`
    (:func:`grasp_forces.conic.meets_tolerances`); :func:`grasp_forces.solve` then checks
    the primal point itself, G x = w and the cones, as for every answer.
    """
    if solver == "SCS":
        return _run_scs(program, tol, max_iter, verbose)
    import clarabel

    A, b, zero, nonneg, sizes = conic_form(program, "upper")
    cones = [clarabel.ZeroConeT(zero)]
    if nonneg:
        cones.append(clarabel.NonnegativeConeT(nonneg))
    cones += [clarabel.PSDTriangleConeT(size) for size in sizes]
    result = solve_conic(None, program.q, A, b, cones, tol=tol, max_iter=max_iter, verbose=verbose)
    name = result.info.get("clarabel_status", "")
    status, message = result.status, result.message
    if name == "Solved":
        status = "optimal"
    elif status != "infeasible" and meets_tolerances(
        result, REDUCED_TOL * tol, max(tol, CHECK_TOL)
    ):
        status = "optimal"
        info = result.info
        message += (
            f", at an iterate with gap {abs(info['cost_primal'] - info['cost_dual']):.2g}, "
            f"residuals {info['res_primal']:.1e} (primal), {info['res_dual']:.1e} (dual)"
        )
    elif status == "optimal":  # AlmostSolved: reduced accuracy is not accepted
        status = "error"
        message += " (not accepted: the solver missed its tolerances)"
    costs = (result.info.get("cost_primal", np.nan), result.info.get("cost_dual", np.nan))
    return result.x, status, message, result.nit, costs


#: SCS's status_val → the library's status; "inaccurate" optima are not accepted.
_SCS_STATUS = {1: "optimal", -2: "infeasible", -7: "infeasible"}


def _run_scs(program: LMIProgram, tol: float, max_iter: int, verbose: bool):
    """:func:`_run` with SCS (first order: its iteration counts run to tens of thousands)."""
    try:
        import scs
    except ImportError as exc:
        raise OptionError("solver: 'SCS' needs the scs package (the 'solvers' extra)") from exc
    A, b, zero, nonneg, sizes = conic_form(program, "lower")
    cone = {"z": zero, "l": nonneg, "s": sizes}
    settings = {"eps_abs": tol, "eps_rel": tol, "max_iters": max(max_iter, 100_000)}
    solution = scs.SCS({"A": A, "b": b, "c": program.q}, cone, verbose=verbose, **settings).solve()
    info = solution["info"]
    status = _SCS_STATUS.get(int(info["status_val"]), "error")
    message = f"SCS: {info['status']}"
    z = np.asarray(solution["x"], dtype=float)
    if status == "infeasible":
        z = np.full(program.n, np.nan)
    return z, status, message, int(info["iter"]), (float(info["pobj"]), float(info["dobj"]))


def _check_solver(solver) -> str:
    """The solver name, case-insensitive."""
    return choice(solver.upper() if isinstance(solver, str) else solver, "solver", SOLVERS)


def _independent_rows(grasp: Grasp, wrench: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(U_rᵀG, U_rᵀw): the r = rank G independent combinations of G x = w (G, w at rank 6);
    ``wrench`` lies in range(G) (:func:`grasp_forces.solve` sees to it)."""
    if grasp.rank == 6:
        return np.asarray(grasp.G), wrench
    U = grasp.svd[0][:, : grasp.rank].T
    return U @ grasp.G, U @ wrench


def _p_blocks(grasp: Grasp) -> list[tuple[np.ndarray, dict[int, np.ndarray]]]:
    """P's blocks as (constant, {x index: coefficient}): every P_i(x_i), then every f_max − f_n."""
    blocks, slacks = [], []
    for s, contact in zip(grasp.slices(), grasp.contacts):
        E = block_basis(contact)
        blocks.append((np.zeros(E.shape[1:]), {s.start + j: E[j] for j in range(contact.dim)}))
        if contact.f_max is not None:
            normal = s.start + contact.contact_model.normal_index
            slacks.append((np.full((1, 1), contact.f_max), {normal: -np.ones((1, 1))}))
    return blocks + slacks


def phi_units(wrench: np.ndarray) -> tuple[tuple[float, float], ...]:
    """The units (u, v) Φ's SDP is posed in (P in u N, P⁻¹ in v N⁻¹; :func:`_phi_program`), in
    turn until Clarabel's answer is accepted. For a load's unit F = 2ⁿ
    (:func:`grasp_forces.bhm.start.force_unit`) above 1 N: u = v = 2^⌊n/2⌋ ≈ √F, u = v =
    2^⌊3n/4⌋ ≈ F^¾, then the same u with v = 1/u; below 1 N: newtons, then u = 1/v = F; at
    F = 1 newtons.

    At Φ's optimum P's eigenvalues run from O(1) N (where tr(W_p P) and tr(W_i P⁻¹) balance)
    to O(F) N above 1 N, P⁻¹'s from O(1/F) to O(1): u = v = √F centres P's, u = 1/v = √F
    both (with force limits at 10 × the load Clarabel stopped short of its tolerances in the
    first two). Below 1 N P⁻¹ dominates, P is O(F) and P⁻¹ O(1/F): u = 1/v = F makes
    both O(1). Newtons come first there: they certify infeasibility on rank-deficient grasps
    where the scaled SDP runs to max_iter (docs/bhm.md, "Units of Φ's SDP").
    """
    exponent = math.frexp(force_unit(wrench))[1] - 1
    if exponent == 0:
        return ((1.0, 1.0),)
    if exponent < 0:
        load = math.ldexp(1.0, exponent)
        return ((1.0, 1.0), (load, 1.0 / load))
    half, three_quarters = (math.ldexp(1.0, (exponent * k) // 4) for k in (2, 3))
    return ((half, half), (three_quarters, three_quarters), (half, 1.0 / half))


def _phi_program(
    grasp: Grasp, wrench: np.ndarray, weights: Weights, units: tuple[float, float]
) -> tuple[LMIProgram, float, float]:
    """(program, constant, c): Φ/c (eq. 17), c = max(u, v), with P in units of u N and P⁻¹
    (Y) in units of v N⁻¹, (u, v) = ``units``; one Schur-complement LMI per block of P.

    Block b: [[P_b(x), R_b], [R_b, Y_b]] ⪰ 0 with R_b = W_i,b^{1/2} under the congruence
    diag(u^{-½} I, v^{-½} I), i.e. [[P_b/u, R_b/√(uv)], [R_b/√(uv), Y_b/v]] ⪰ 0, in the
    variables z = (x/u, svec(Y_b/v) per block) (P is linear in x, so
    P_b(x)/u = C_b/u + Σ_j (x_j/u) A_j); cost (u tr(W_p,b P_b/u) + v tr(Y_b/v))/c: the same
    minimiser as Φ. The constant is tr(W_p C)/c of the f_max blocks (p_s f_max/c, 0 under the
    default weights).
    """
    unit, dual = units
    blocks = _p_blocks(grasp)
    sizes = [C.shape[0] for C, _ in blocks]
    n = grasp.m + sum(s * (s + 1) // 2 for s in sizes)
    q = np.zeros(n)
    G, w = _independent_rows(grasp, wrench)
    program = LMIProgram(n, q, np.hstack((G, np.zeros((len(w), n - grasp.m)))), w / unit)
    scale = max(unit, dual)
    constant, offset = 0.0, grasp.m
    for (C, terms), Wp, Wi, size in zip(blocks, weights.p_blocks, weights.i_blocks, sizes):
        values, vectors = np.linalg.eigh(Wi)
        R = (vectors * np.sqrt(values)) @ vectors.T / math.sqrt(unit * dual)
        full = np.zeros((2 * size, 2 * size))
        full[:size, :size], full[:size, size:], full[size:, :size] = C / unit, R, R
        lifted = {}
        for var, A in terms.items():
            lifted[var] = np.zeros_like(full)
            lifted[var][:size, :size] = A
            q[var] += float((Wp * A).sum()) * unit / scale
        for i, j in zip(*svec_indices(size, "upper")):  # Y_b's entries: unit symmetric matrices
            entry = np.zeros_like(full)
            entry[size + i, size + j] = entry[size + j, size + i] = 1.0
            lifted[offset] = entry
            q[offset] = dual / scale if i == j else 0.0
            offset += 1
        program.add(full, lifted)
        constant += float((Wp * C).sum()) / scale
    return program, constant, scale


def _min_normal_program(grasp: Grasp, wrench: np.ndarray) -> LMIProgram:
    """min Σ f_n s.t. G x = w, P_i(x)/min(1, μ) ⪰ 0 (the residual in newtons of f_n, as
    :func:`grasp_forces.conic.cone_rows`), f_max − f_n ≥ 0."""
    q = np.zeros(grasp.m)
    q[grasp.normal_indices] = 1.0
    G, w = _independent_rows(grasp, wrench)
    program = LMIProgram(grasp.m, q, G, w)
    blocks = _p_blocks(grasp)
    scales = [1.0 / min(1.0, c.mu) for c in grasp.contacts] + [1.0] * len(blocks)
    for (C, terms), scale in zip(blocks, scales):
        program.add(scale * C, {j: scale * A for j, A in terms.items()})
    return program


@register_method(
    "sdp",
    models={"fp", "pcwf", "sf"},
    objectives=("bhm", "min_normal"),
    description="friction cones as LMIs P_i ⪰ 0 (Clarabel or SCS): the BHM objective exactly, or min Σ f_n",
    nondimensional=True,
)
def solve_sdp(
    problem: ForceProblem,
    *,
    W_p=None,
    W_i=None,
    solver: str = "CLARABEL",
    tol: float | None = None,
    max_iter: int = 200,
    verbose: bool = False,
) -> BackendResult:
    """The SDP of ``problem.objective`` (``"bhm"``: Φ with W_p, W_i; ``"min_normal"``: Σ f_n).

    ``tol``: the solver's tolerances, by default :data:`DEFAULT_TOL` of the objective.
    """
    solver = _check_solver(solver)
    tol = DEFAULT_TOL[problem.objective] if tol is None else tolerance(tol)
    grasp = problem.grasp
    if problem.objective == "min_normal" and (W_p is not None or W_i is not None):
        raise OptionError("W_p: the weights W_p, W_i belong to the 'bhm' objective only")
    info = {"backend": solver.lower()}
    if problem.objective == "min_normal":
        program = _min_normal_program(grasp, problem.wrench)
        z, status, message, iterations, _ = _run(program, solver, tol, max_iter, verbose)
        if status != "optimal":
            return BackendResult(np.full(grasp.m, np.nan), status, message, iterations, info=info)
        return BackendResult(np.array(z[: grasp.m]), "optimal", message, iterations, info=info)
    weights = Weights(structure(grasp.contacts), W_p, W_i)
    iterations, messages, statuses = 0, [], set()
    for unit in phi_units(problem.wrench):
        x, status, message, nit, fun = _solve_phi(
            problem, weights, unit, solver, tol, max_iter, verbose
        )
        iterations += nit
        if unit != (1.0, 1.0):
            message += f" (P posed in units of {unit[0]:g} N, P⁻¹ of {unit[1]:g} N⁻¹)"
        messages.append(message)
        statuses.add(status)
        if status in ("optimal", "singular"):
            break
    message = "; then ".join(messages)
    if status != "optimal" and statuses & {"singular", "error", "infeasible"}:
        reached = x if status == "singular" else None
        return _thin_interior(problem, solver, tol, message, iterations, info, reached, fun)
    if status != "optimal":
        return BackendResult(np.full(grasp.m, np.nan), status, message, iterations, info=info)
    return BackendResult(x, "optimal", message, iterations, fun=fun, info=info)


def _solve_phi(
    problem: ForceProblem,
    weights: Weights,
    unit: tuple[float, float],
    solver: str,
    tol: float,
    max_iter: int,
    verbose: bool,
) -> tuple[np.ndarray, str, str, int, float | None]:
    """(x, status, message, iterations, Φ) of Φ's SDP posed in the units ``unit`` of
    :func:`phi_units`.

    The solver's x is moved onto G x = w (:func:`_on_wrench`), so that Φ(x) ≥ Φ*: "optimal"
    only where then P(x) ≻ 0 and Φ(x) lies within :data:`PHI_TOL` (1 + |Φ|) of the dual
    bound, or else the solver's own x does; "singular", with the solver's own x (for the acceptance check to judge) and its
    estimate of Φ, where P is singular at either.
    """
    grasp = problem.grasp
    program, constant, scale = _phi_program(grasp, problem.wrench, weights, unit)
    z, status, message, iterations, costs = _run(program, solver, tol, max_iter, verbose)
    x = unit[0] * np.array(z[: grasp.m])
    primal, dual, constant = (scale * value for value in (*costs, constant))
    if status != "optimal":
        return x, status, message, iterations, None
    on_wrench = _on_wrench(grasp, problem.wrench, x)
    if min(_min_eigenvalue(grasp, x), _min_eigenvalue(grasp, on_wrench)) <= 0.0:
        return x, "singular", message, iterations, primal + constant
    # The x on G x = w first; else the solver's own x, its residual in G x = w then judged by
    # the acceptance check (near an f_max limit the correction can cost more Φ than it saves).
    for candidate in (on_wrench, x):
        fun = _phi(grasp, weights, candidate)
        excess = fun - (dual + constant)
        if excess <= PHI_TOL * (1.0 + abs(fun)):
            return candidate, "optimal", message, iterations, fun
    message += (
        f"; not accepted: Φ(x) = {fun:.10g} exceeds the dual bound by {excess:.3g} "
        "(the solver's residuals hide part of Φ)"
    )
    return on_wrench, "error", message, iterations, None


def _on_wrench(grasp: Grasp, wrench: np.ndarray, x: np.ndarray) -> np.ndarray:
    """x plus the least-norm correction onto G x = w. The solver's residual in G x = w, at its
    tolerance, is relative to max(1, ‖w‖): below 1 N a relative error of up to 1e-9/‖w‖ in
    the load, which near an f_max limit let Φ(x) fall 1e-5 below Φ* (docs/bhm.md, "The SDP")."""
    G, w = _independent_rows(grasp, wrench)
    return x + np.linalg.lstsq(G, w - G @ x, rcond=None)[0]


def _phi(grasp: Grasp, weights: Weights, x: np.ndarray) -> float:
    """Φ(P(x)) = Σ_b tr(W_p,b P_b) + tr(W_i,b P_b⁻¹) (eq. 17) at an x with P(x) ≻ 0: the value of
    the x returned, not the solver's estimate of it."""
    total = 0.0
    for (C, terms), Wp, Wi in zip(_p_blocks(grasp), weights.p_blocks, weights.i_blocks):
        P = C + sum(x[j] * A for j, A in terms.items())
        total += float((Wp * P).sum() + (Wi * np.linalg.inv(P)).sum())
    return total


def _thin_interior(
    problem: ForceProblem,
    solver: str,
    tol: float,
    message: str,
    iterations: int,
    info: dict,
    reached: np.ndarray | None = None,
    fun: float | None = None,
) -> BackendResult:
    """Φ failed, was found infeasible or returned a singular P: "infeasible" only with a certificate.

    Without a linear cost on the f_max blocks (the default W_p = 0 there) Clarabel can fail
    instead of certifying an infeasible limit, and an interior thinner than its tolerance
    defeats it too. The LMI test decides, on the problem in units of the load (the test is
    homogeneous: t* scales with the forces, :mod:`grasp_forces.scaling`): t* < −tol'
    (tol' = max(tol, 1e-7)(1 + ‖w‖), the accuracy of t*) proves that no x is strictly
    inside. ``reached``: the solver's x at its tolerance with a singular P. Where the test
    finds forces strictly inside (t* > tol'), Φ's optimum exists and lies closer to the cone
    boundary than the solver resolves (at large loads its margin is O(1) N against f_n), so
    ``reached`` is the answer, "optimal", for the acceptance check to judge; otherwise there
    may be an interior too thin to resolve, an "error".
    """
    grasp, wrench = problem.grasp, problem.wrench
    scaling = problem_scaling(
        grasp, wrench, "min_normal"
    )  # any homogeneous objective: forces scaled
    force = 1.0 if scaling is None else scaling.force
    units_grasp, units_wrench = (
        (grasp, wrench) if scaling is None else (scaling.grasp(grasp), scaling.wrench(wrench))
    )
    accuracy = max(tol, 1e-7)
    check = lmi_force_feasibility(units_grasp, units_wrench, solver=solver, tol=accuracy)
    t_star = -np.inf if check.fun is None else float(check.fun)  # -inf unless solved
    margin = t_star * force
    nan = np.full(grasp.m, np.nan)
    if check.status == "optimal" and t_star < -accuracy * (
        1.0 + float(np.linalg.norm(units_wrench))
    ):
        return BackendResult(
            nan,
            "infeasible",
            f"{NO_INTERIOR}: {message}; the LMI test finds no forces strictly "
            f"inside the cones (margin {margin:.3g} N)",
            iterations,
            info=info,
        )
    if (
        reached is not None
        and check.status == "optimal"
        and t_star > accuracy * (1.0 + float(np.linalg.norm(units_wrench)))
    ):
        return BackendResult(
            np.array(reached),
            "optimal",
            f"{message}; the optimum lies within the solver's tolerance of the "
            f"cone boundary (LMI margin {margin:.3g} N)",
            iterations,
            fun=fun,
            info=info,
        )
    return BackendResult(
        nan,
        "error",
        f"{message}; the interior, if any, is thinner than the solver resolves "
        f"(LMI margin {margin:.3g} N)",
        iterations,
        info=info,
    )


def _min_eigenvalue(grasp: Grasp, x: np.ndarray) -> float:
    """λ_min of P(x), every block including the f_max ones."""
    values = [
        np.linalg.eigvalsh(C + sum(x[j] * A for j, A in terms.items())).min()
        for C, terms in _p_blocks(grasp)
    ]
    return float(min(values))


def lmi_force_feasibility(
    grasp: Grasp, wrench=None, *, solver: str = "CLARABEL", tol: float = 1e-8, verbose: bool = False
) -> BackendResult:
    """Han–Trinkle–Li LMI tests: force closure (``wrench=None``) or force feasibility of a wrench.

    The result of the optimisation max t: ``fun`` is t* = max t with every block of
    P(x) ⪰ t I (N), the distance of the best x from the cone boundaries measured by
    λ_min(P_i) = μ f_n − ‖(f_t, μ m_n/μ_t)‖ (−inf unless solved); ``x`` attains it (NaN
    unless solved); ``info["feasible"]`` is the verdict below.

    Force closure: rank G = 6 and t* > 0 for max t s.t. G x = 0, Σ f_n = 1,
    P(x) ⪰ t I (an internal force strictly inside every cone; MLS Prop. 5.2).
    Force feasibility: t* > 0 for max t s.t. G x = wrench, P(x) ⪰ t I including the
    f_max blocks, with t ≤ 1 + ‖wrench‖ to keep the problem bounded when internal
    forces exist. "Feasible" means t* > tol (1 + ‖wrench‖).
    """
    solver = _check_solver(solver)
    if not isinstance(grasp, Grasp):
        raise ValueError(f"grasp: expected a Grasp, got {type(grasp).__name__}")
    m = grasp.m
    t = m  # z = (x, t)
    q = np.zeros(m + 1)
    q[t] = -1.0
    blocks = _p_blocks(grasp)
    if wrench is None:
        w = np.zeros(6)
        G, _ = _independent_rows(grasp, w)
        total = np.zeros((1, m + 1))
        total[0, grasp.normal_indices] = 1.0
        E = np.vstack((np.hstack((G, np.zeros((len(G), 1)))), total))
        program = LMIProgram(m + 1, q, E, np.append(np.zeros(len(G)), 1.0))
        blocks = blocks[: len(grasp.contacts)]  # no f_max blocks
    else:
        w = finite_vector(wrench, 6, "wrench")
        unreachable = grasp.unreachable(w)
        if unreachable > tol * (1.0 + float(np.linalg.norm(w))):
            message = f"wrench not in the range of G: ‖(I − GG⁺)w‖ = {unreachable:.3e}"
            return BackendResult(
                np.full(m, np.nan), "infeasible", message, fun=-np.inf, info={"feasible": False}
            )
        G, w_r = _independent_rows(grasp, grasp.project_to_range(w) if unreachable else w)
        program = LMIProgram(m + 1, q, np.hstack((G, np.zeros((len(G), 1)))), w_r)
        program.add(np.full((1, 1), 1.0 + float(np.linalg.norm(w))), {t: -np.ones((1, 1))})
    for C, terms in blocks:
        program.add(C, terms | {t: -np.eye(C.shape[0])})
    z, status, message, _, _ = _run(program, solver, tol, 200, verbose)
    if status != "optimal":
        return BackendResult(
            np.full(m, np.nan), status, message, fun=-np.inf, info={"feasible": False}
        )
    margin = float(z[t])
    feasible = margin > tol * (1.0 + float(np.linalg.norm(w)))
    if wrench is None and grasp.rank < 6:
        feasible = False
        message += "; rank G < 6"
    return BackendResult(np.array(z[:m]), status, message, fun=margin, info={"feasible": feasible})
