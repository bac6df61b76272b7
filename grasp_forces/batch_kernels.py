"""Compiled (numba) kernels of batch evaluation (:mod:`grasp_forces.batch`): one loop over N grasps.

Per grasp, in the padded scaled coordinates of :mod:`grasp_forces.kernels`: the grasp map;
its singular values by an LQ reduction to 6 × 6 and one-sided Jacobi (:func:`jacobi_svd`),
which give σ_min and the rank (:func:`_rows`); the internal-force
margin (or, verdict only, the first proof of either side of the threshold) by a primal–dual
interior-point method (:func:`conic_ipm`, Mehrotra predictor–corrector with
Nesterov–Todd scaling) on the smaller of its dual program (:func:`dual_rows`) and the
program in null-space coordinates (:func:`null_space_qr`); for a wrench, a
strictly feasible start — the least-norm forces squeezed along the max-margin internal
force when the grasp is force closure, else phase one by the same method — then the BHM
forces by Newton on Φ in null-space coordinates (:func:`phi_newton`) and min Σ f_n by the
interior-point method. Where it does not converge, the barrier method of
:mod:`grasp_forces.kernels` takes over. Scratch arrays are allocated once per batch.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from grasp_forces import kernels as K
from grasp_forces.grasp import CERTIFY_RTOL, RANK_RTOL
from grasp_forces.problem import CHECK_TOL

U = K.U

#: Accuracy of the reported margins and min-Σf_n values: gap ≤ abs + rel·|value|.
MARGIN_ABS, MARGIN_REL = 1e-10, 1e-7
VALUE_REL = 1e-8
#: Newton iterations of Φ (solve's default), and its test.
BHM_TOL, BHM_MAX_ITER = 1e-8, 50
#: The final test, relative to the optimum's Φ: one more (quadratically convergent) step.
BHM_FINAL_TOL = 1e-12
#: Infeasibility is reported only when proven by this margin (times 1 + ‖w‖): nearer to the
#: boundary the per-grasp API's own tolerances decide, and the row is solved by it.
DECIDED = 1e-6
#: The dual margin program is used where its unit rows are independent by this pivot (the
#: Cholesky factor's diagonal of their Gram matrix: below it, e.g. with every normal
#: parallel, the normal-force sum lies near the span of G's rows) and its margin lies
#: outside this band about 0 (there the margin is most sensitive to rounding and decides
#: the verdict); elsewhere the null-space program, whose iterates are exact internal forces.
DUAL_PIVOT, DUAL_BAND = 1e-6, 1e-6
#: The dual program's start: its slack aims at this fraction of the central path's μ x⁻¹ (a
#: step towards the path, measured 6.9 → 6.5 interior-point iterations at k = 4).
DUAL_CENTRING = 0.6
#: Interior-point iterations, the fraction of the step to the cone boundary, and the dual
#: residual (relative to 1 + ‖c‖∞ + ‖λ‖∞, the size of its terms) below which the duality
#: gap sᵀλ + |r_dᵀz| bounds the error (to first order in the residual).
IPM_MAX_ITER, IPM_STEP, IPM_DUAL_TOL = 60, 0.99, 1e-9
#: The fast-math flags of the hot kernels: fused multiply–adds only (shorter dependency
#: chains, one rounding instead of two); no other flag, as the kernels rely on inf and NaN.
FMA = {"contract"}
#: One-sided Jacobi: sweeps, and the relative off-diagonal size that counts as orthogonal.
JACOBI_SWEEPS, JACOBI_TOL = 60, 1e-12
#: A sweep's 15 row pairs in 5 rounds of 3 disjoint pairs (a round-robin ordering): the
#: rotations of a round do not depend on each other, so the processor overlaps them.
JACOBI_PAIRS = np.array(
    [
        [0, 1], [2, 3], [4, 5],
        [0, 2], [1, 4], [3, 5],
        [0, 3], [1, 5], [2, 4],
        [0, 4], [1, 3], [2, 5],
        [0, 5], [1, 2], [3, 4],
    ]
)  # fmt: skip


# --- rank and σ_min ---------------------------------------------------------------------
@njit(cache=True)
def _rows(G, G_u, scale, B, s, J, A, w, w_r):
    """A ← the independent rows of G_u (G_u itself at certified rank 6, else U_rᵀ G_u from the
    SVD of G), w_r ← the same rows of w; returns (rank, ‖(I − GG⁺)w‖, σ_min of G_s).

    σ_min and σ_max of G_s = D G (D = diag(1, 1, 1, 1/L, 1/L, 1/L), L = ``scale``) come from
    :func:`jacobi_svd`; those of G = D⁻¹G_s lie within the factors min(1, L) and max(1, L) of
    them, which certifies rank 6 as :meth:`grasp_forces.Grasp.rank`'s Cholesky bound does:
    when the bounds' ratio exceeds CERTIFY_RTOL (≫ RANK_RTOL and the O(ε) error of the
    computed σ), the rank rule counts six. Otherwise the rule decides on the singular values
    of G itself (:func:`jacobi_svd` with its left singular vectors). σ_min is 0 when rank G < 6;
    B, s and J are the scratch of :func:`jacobi_svd`."""
    size = G_u.shape[1]
    smin = 0.0
    if G.shape[1] >= 6:
        jacobi_svd(G, scale, B, s, J, False)
        smin, smax = s.min(), s.max()
        if smin * min(1.0, scale) > CERTIFY_RTOL * max(smax * max(1.0, scale), 1.0):
            A[:6, :] = G_u
            w_r[:6] = w
            return 6, 0.0, smin
    jacobi_svd(G, 1.0, B, s, J, True)
    threshold = RANK_RTOL * max(s.max(), 1.0)
    r = 0
    unreachable = 0.0
    for i in range(6):
        v = 0.0
        for j in range(6):
            v += J[i, j] * w[j]
        if not s[i] > threshold:
            unreachable += v * v
            continue
        w_r[r] = v
        for c in range(size):
            total = 0.0
            for j in range(6):
                total += J[i, j] * G_u[j, c]
            A[r, c] = total
        r += 1
    return r, math.sqrt(unreachable), smin if r == 6 else 0.0


@njit(cache=True, error_model="numpy", fastmath=FMA)
def jacobi_svd(G, scale, B, s, J, rotations):
    """s ← the singular values of G_s = diag(1, 1, 1, 1/L, 1/L, 1/L) G (L = ``scale``, G 6 × m;
    in no order) and, with ``rotations``, J ← the orthogonal 6 × 6 with J G_s = diag(s) Vᵀ
    (its rows: the left singular vectors). G_s is copied into B (7 × max(m, 6); row 6 is
    scratch): for
    m > 6 first G_s = [L₆ 0] Q by Householder reflectors from the right (backward stable: every
    σ moves by O(ε)‖G_s‖, as LAPACK's SVD), then one-sided Jacobi (Hestenes) on the six rows
    of the 6 × min(m, 6) factor: the rows are rotated pairwise (in the order of JACOBI_PAIRS;
    the same rotations on J, from I) until every pair's cosine is ≤ JACOBI_TOL, which bounds the relative error of every
    σ² by 5·JACOBI_TOL (Demmel–Veselić); the singular values are then the row norms."""
    m = G.shape[1]
    for i in range(6):
        f = 1.0 if i < 3 else 1.0 / scale
        for c in range(m):
            B[i, c] = G[i, c] * f
    if rotations:
        for i in range(6):
            for j in range(6):
                J[i, j] = 1.0 if i == j else 0.0
    width = min(m, 6)
    v = B[6]
    for j in range(6 if m > 6 else 0):
        # The reflector I − 2vvᵀ/‖v‖² mapping row j's tail B[j, j:] onto α e_j.
        norm = 0.0
        for c in range(j, m):
            norm += B[j, c] * B[j, c]
        if norm == 0.0:
            continue
        alpha = -math.sqrt(norm) if B[j, j] >= 0.0 else math.sqrt(norm)
        v[j] = B[j, j] - alpha
        length = v[j] * v[j]
        for c in range(j + 1, m):
            v[c] = B[j, c]
            length += v[c] * v[c]
        B[j, j] = alpha
        for c in range(j + 1, m):
            B[j, c] = 0.0
        f = 2.0 / length
        for i in range(j + 1, 6):
            total = 0.0
            for c in range(j, m):
                total += B[i, c] * v[c]
            total *= f
            for c in range(j, m):
                B[i, c] -= total * v[c]
    norms = v
    for _ in range(JACOBI_SWEEPS):
        for i in range(6):
            total = 0.0
            for c in range(width):
                total += B[i, c] * B[i, c]
            norms[i] = total
        rotated = False
        for pair in range(15):
            p, q = JACOBI_PAIRS[pair, 0], JACOBI_PAIRS[pair, 1]
            gamma = 0.0
            for c in range(width):
                gamma += B[p, c] * B[q, c]
            alpha, beta = norms[p], norms[q]
            if not gamma * gamma > JACOBI_TOL * JACOBI_TOL * alpha * beta:
                continue
            rotated = True
            zeta = (beta - alpha) / (2.0 * gamma)
            t = math.copysign(1.0, zeta) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
            cos = 1.0 / math.sqrt(1.0 + t * t)
            sin = cos * t
            for c in range(width):
                x, y = B[p, c], B[q, c]
                B[p, c] = cos * x - sin * y
                B[q, c] = sin * x + cos * y
            if rotations:
                for c in range(6):
                    x, y = J[p, c], J[q, c]
                    J[p, c] = cos * x - sin * y
                    J[q, c] = sin * x + cos * y
            norms[p], norms[q] = alpha - t * gamma, beta + t * gamma
        if not rotated:
            break
    for i in range(6):
        total = 0.0
        for c in range(width):
            total += B[i, c] * B[i, c]
        s[i] = math.sqrt(total)


# --- a primal–dual interior-point method on second-order cones ---------------------------
#: Rows of the interior-point method's vector scratch V (m_c columns each) and N (n columns).
S_, LAM, RHO, NT_V, D, WDZ, DS, DL, DS_A, DL_A, BETA, INV_BETA = range(12)
RD, DZ, DZ_A, INV_D = range(4)


@njit(cache=True, error_model="numpy", inline="always", fastmath=FMA)
def _nt_scaling(V, i, lo, hi):
    """The Nesterov–Todd scaling W = β(2vvᵀ − J) of cone i (rows lo:hi; a nonnegative ray when
    hi = lo + 1) with W λ = W⁻¹ s, from V's rows S_ and LAM: v into row NT_V, β and 1/β into
    rows BETA and INV_BETA at column i. False outside the cones."""
    a2, b2, dot = V[S_, lo] * V[S_, lo], V[LAM, lo] * V[LAM, lo], V[S_, lo] * V[LAM, lo]
    for j in range(lo + 1, hi):
        a2 -= V[S_, j] * V[S_, j]
        b2 -= V[LAM, j] * V[LAM, j]
        dot += V[S_, j] * V[LAM, j]
    if not (a2 > 0.0 and b2 > 0.0 and V[S_, lo] > 0.0 and V[LAM, lo] > 0.0):
        return False
    a, b = math.sqrt(a2), math.sqrt(b2)
    iab = 1.0 / (a * b)
    ia, ib = b * iab, a * iab
    gamma = math.sqrt(0.5 * (1.0 + dot * iab))
    w0 = (V[S_, lo] * ia + V[LAM, lo] * ib) * (0.5 / gamma)
    root = math.sqrt(2.0 * (w0 + 1.0))
    V[NT_V, lo] = 0.5 * root
    f = 0.5 / (gamma * root)
    for j in range(lo + 1, hi):
        V[NT_V, j] = (V[S_, j] * ia - V[LAM, j] * ib) * f
    V[BETA, i], V[INV_BETA, i] = math.sqrt(a * ib), math.sqrt(b * ia)
    return True


@njit(cache=True, error_model="numpy", inline="always", fastmath=FMA)
def _apply_w(X, xr, lo, hi, V, i, inverse, Y, yr):
    """Y[yr, lo:hi] ← W X[xr, lo:hi] (or W⁻¹ = (2Jv vᵀJ − J)/β) on cone i (in place allowed)."""
    sign = -1.0 if inverse else 1.0
    p = V[NT_V, lo] * X[xr, lo]
    for j in range(lo + 1, hi):
        p += sign * V[NT_V, j] * X[xr, j]
    f = V[INV_BETA, i] if inverse else V[BETA, i]
    Y[yr, lo] = f * (2.0 * V[NT_V, lo] * p - X[xr, lo])
    q = 2.0 * sign * p
    for j in range(lo + 1, hi):
        Y[yr, j] = f * (q * V[NT_V, j] + X[xr, j])


@njit(cache=True, error_model="numpy", inline="always", fastmath=FMA)
def _max_step(V, x, dx, lo, hi):
    """The largest α with V[x] + α V[dx] in the cone (V[x] inside; inf when every α ≥ 0 is):
    the smallest positive root of det(x + α dx) = c + bα + aα², det y = y₀² − ‖y₁‖²."""
    x0, d0 = V[x, lo], V[dx, lo]
    if hi == lo + 1:
        return -x0 / d0 if d0 < 0.0 else math.inf
    c, b, a = x0 * x0, x0 * d0, d0 * d0
    for j in range(lo + 1, hi):
        c -= V[x, j] * V[x, j]
        b -= V[x, j] * V[dx, j]
        a -= V[dx, j] * V[dx, j]
    b *= 2.0
    if not c > 0.0:
        return 0.0
    if a == 0.0:
        return -c / b if b < 0.0 else math.inf
    disc = b * b - 4.0 * a * c
    if disc < 0.0:
        return math.inf
    q = -0.5 * (b + math.copysign(math.sqrt(disc), b))
    best = math.inf
    if q / a > 0.0:
        best = q / a
    if q != 0.0 and c / q > 0.0:
        best = min(best, c / q)
    return best


@njit(cache=True, error_model="numpy", inline="always", fastmath=FMA)
def _step(V, cones, n_cones):
    """The largest α_p, α_d ≤ 1/IPM_STEP keeping s + α_p Δs and λ + α_d Δλ in every cone."""
    primal = dual = 1.0 / IPM_STEP
    for i in range(n_cones):
        lo, hi = cones[i], cones[i + 1]
        primal = min(primal, _max_step(V, S_, DS, lo, hi))
        dual = min(dual, _max_step(V, LAM, DL, lo, hi))
    return primal, dual


@njit(cache=True, error_model="numpy", inline="always", fastmath=FMA)
def _direction(MT, WMT, H, n, m_c, V, N, dz, cones, n_cones):
    """The Newton direction for the scaled complementarity right-hand side V[D]: H Δz =
    (W⁻¹M)ᵀd − r_d (H = MᵀW⁻²M, its Cholesky factor with the reciprocal diagonal in
    N[INV_D]) into N[dz]; V[WDZ] = W⁻¹MΔz, V[DS] = MΔz (from M itself: W is ill-conditioned
    near the optimum), V[DL] = Δλ = W⁻¹(d − W⁻¹MΔz)."""
    for j in range(n):
        total = -N[RD, j]
        for i in range(m_c):
            total += WMT[j, i] * V[D, i]
        N[dz, j] = total
    for i in range(n):
        total = N[dz, i]
        for l in range(i):
            total -= H[i, l] * N[dz, l]
        N[dz, i] = total * N[INV_D, i]
    for i in range(n - 1, -1, -1):
        total = N[dz, i]
        for l in range(i + 1, n):
            total -= H[l, i] * N[dz, l]
        N[dz, i] = total * N[INV_D, i]
    for i in range(m_c):
        a = b = 0.0
        for j in range(n):
            a += WMT[j, i] * N[dz, j]
            b += MT[j, i] * N[dz, j]
        V[WDZ, i] = a
        V[DS, i] = b
        V[DL, i] = V[D, i] - a
    for i in range(n_cones):
        _apply_w(V, DL, cones[i], cones[i + 1], V, i, True, V, DL)


@njit(cache=True, error_model="numpy", inline="always", fastmath=FMA)
def _slack(z, n, h, m_c, MT, V):
    """V[S_] ← s = h + M z, afresh."""
    for i in range(m_c):
        total = h[i]
        for j in range(n):
            total += MT[j, i] * z[j]
        V[S_, i] = total


@njit(cache=True, error_model="numpy", inline="always", fastmath=FMA)
def _dual_residual(n, m_c, MT, c, V, N):
    """N[RD] ← r_d = c − Mᵀλ."""
    for j in range(n):
        total = c[j]
        for i in range(m_c):
            total -= MT[j, i] * V[LAM, i]
        N[RD, j] = total


@njit(cache=True, error_model="numpy", fastmath=FMA)
def identity_start(MT, c, n, m_c, cones, n_cones, V):
    """V[LAM] ← θ e (e: the cones' identities) with θ fitting Mᵀλ = c best in least squares
    (1 where that fit is 0): the dual start of :func:`conic_ipm`."""
    fit = norm2 = 0.0
    for j in range(n):
        total = 0.0
        for i in range(n_cones):
            total += MT[j, cones[i]]
        fit += total * c[j]
        norm2 += total * total
    theta = abs(fit) / norm2 if norm2 > 0.0 and fit != 0.0 else 1.0
    for i in range(m_c):
        V[LAM, i] = 0.0
    for i in range(n_cones):
        V[LAM, cones[i]] = theta


@njit(cache=True, error_model="numpy", fastmath=FMA)
def conic_ipm(
    z,
    n,
    h,
    m_c,
    MT,
    c,
    offset,
    cones,
    n_cones,
    gap_abs,
    gap_rel,
    decide,
    decide_only,
    max_iter,
    V,
    WMT,
    H,
    N,
):
    """min cᵀz (z: the first n entries) subject to s = h + M z in a product of second-order
    cones (rows ``cones[i]:cones[i + 1]`` of the m_c, a ray when one row), from a strictly
    feasible z (overwritten).

    Mehrotra's predictor–corrector with Nesterov–Todd scaling (the cone-LP form of
    CVXOPT's coneqp, eliminated to the n × n system MᵀW⁻²M): s = h + Mz throughout, so
    the iterates stay primal feasible and cᵀz bounds the optimum from above. The primal
    and the dual take their own step lengths α_p, α_d (IPM_STEP of the way to their cones'
    boundary, at most 1), so the dual residual r_d = c − Mᵀλ shrinks by 1 − α_d per step
    (it is computed afresh each iteration); s is carried by the primal step and computed
    afresh before any stop. The
    centring weight is σ = (sᵀλ after the affine step / sᵀλ)². Converged when the residual
    is below IPM_DUAL_TOL (1 + ‖c‖∞ + ‖λ‖∞) and the duality gap sᵀλ + |r_dᵀz| ≤ gap_abs +
    gap_rel·|value|, value = ``offset`` + cᵀz, and the optimum's value is proven on one
    side of ``decide`` (NaN: no side asked).
    ``decide_only``: stop (OPTIMAL) at the first iterate with value < ``decide``, or
    (INFEASIBLE) once the optimum is proven ≥ ``decide``, whatever the accuracy.
    MT holds Mᵀ (rows: the n columns of M); the dual starts from V[LAM] (strictly inside K:
    :func:`identity_start`, or the caller's); V (12 rows), WMT, H and N (4 rows) are scratch.
    Returns (status, iterations, gap).
    """
    _slack(z, n, h, m_c, MT, V)
    c_max = 0.0
    for j in range(n):
        c_max = max(c_max, abs(c[j]))
    gap = math.inf
    for iteration in range(max_iter + 1):
        # r_d afresh every iteration: the Newton step corrects the actual residual.
        _dual_residual(n, m_c, MT, c, V, N)
        fresh = iteration == 0
        while True:
            value = offset
            residual, slack = 0.0, 0.0
            for j in range(n):
                value += c[j] * z[j]
                residual = max(residual, abs(N[RD, j]))
                slack += N[RD, j] * z[j]
            complementarity, lam_max = 0.0, 0.0
            for i in range(m_c):
                complementarity += V[S_, i] * V[LAM, i]
                lam_max = max(lam_max, abs(V[LAM, i]))
            gap = complementarity + abs(slack)
            size = 1.0 + c_max + lam_max
            dual = residual <= IPM_DUAL_TOL * size
            status = -1
            if decide_only:
                if value < decide:  # z alone proves it
                    return K.OPTIMAL, iteration, gap
                if dual and value - gap >= decide:
                    status = K.INFEASIBLE
            else:
                accurate = gap <= gap_abs + gap_rel * abs(value)
                decided = math.isnan(decide) or value < decide or value - gap >= decide
                if dual and accurate and decided:
                    status = K.OPTIMAL
            if status < 0 or fresh:
                break
            # A stop is decided on s computed afresh, not on its updates.
            _slack(z, n, h, m_c, MT, V)
            fresh = True
        if status >= 0:
            return status, iteration, gap
        if iteration == max_iter:
            break
        mu = complementarity / n_cones
        for i in range(n_cones):
            lo, hi = cones[i], cones[i + 1]
            if not _nt_scaling(V, i, lo, hi):
                return K.ERROR, iteration, gap
            _apply_w(V, LAM, lo, hi, V, i, False, V, RHO)
        for j in range(n):
            for i in range(n_cones):
                _apply_w(MT, j, cones[i], cones[i + 1], V, i, True, WMT, j)
            for l in range(j + 1):
                total = 0.0
                for i in range(m_c):
                    total += WMT[j, i] * WMT[l, i]
                H[j, l] = total
        if not K.cholesky(H, n):
            return K.ERROR, iteration, gap
        for j in range(n):
            N[INV_D, j] = 1.0 / H[j, j]
        # Predictor: d = −ρ (the affine-scaling direction).
        for i in range(m_c):
            V[D, i] = -V[RHO, i]
        _direction(MT, WMT, H, n, m_c, V, N, DZ_A, cones, n_cones)
        primal, dual = _step(V, cones, n_cones)
        primal, dual = min(1.0, primal), min(1.0, dual)
        predicted = 0.0
        for i in range(m_c):
            predicted += (V[S_, i] + primal * V[DS, i]) * (V[LAM, i] + dual * V[DL, i])
        sigma = (max(predicted, 0.0) / complementarity) ** 2
        # Corrector: ρ∘d = −ρ∘ρ + σμe − W⁻¹Δs_a ∘ WΔλ_a (WΔλ_a = −ρ − W⁻¹Δs_a), then
        # d = ρ⁻¹∘(that): (ρᵀd, ρ₀d₁ + d₀ρ₁) = r.
        for i in range(m_c):
            V[DS_A, i] = V[WDZ, i]
            V[DL_A, i] = -V[RHO, i] - V[WDZ, i]
        for i in range(n_cones):
            lo, hi = cones[i], cones[i + 1]
            rho0 = V[RHO, lo]
            r0 = sigma * mu - rho0 * rho0 - V[DS_A, lo] * V[DL_A, lo]
            for j in range(lo + 1, hi):
                rj = -2.0 * rho0 * V[RHO, j] - (V[DS_A, lo] * V[DL_A, j] + V[DL_A, lo] * V[DS_A, j])
                r0 -= V[RHO, j] * V[RHO, j] + V[DS_A, j] * V[DL_A, j]
                V[D, j] = rj
            det, dot = rho0 * rho0, rho0 * r0
            for j in range(lo + 1, hi):
                det -= V[RHO, j] * V[RHO, j]
                dot -= V[RHO, j] * V[D, j]
            d0 = dot / det
            V[D, lo] = d0
            for j in range(lo + 1, hi):
                V[D, j] = (V[D, j] - d0 * V[RHO, j]) / rho0
        _direction(MT, WMT, H, n, m_c, V, N, DZ, cones, n_cones)
        primal, dual = _step(V, cones, n_cones)
        primal, dual = min(1.0, IPM_STEP * primal), min(1.0, IPM_STEP * dual)
        # s + α_p Δs = h + M z (Δs = M Δz).
        for j in range(n):
            z[j] += primal * N[DZ, j]
        for i in range(m_c):
            V[LAM, i] += dual * V[DL, i]
            V[S_, i] += primal * V[DS, i]
    return K.MAX_ITER, max_iter, gap


@njit(cache=True, error_model="numpy", fastmath=FMA)
def null_space_qr(A, r, rhs, models, Z, u0, real, M, X):
    """Z[:, :dim] ← an orthonormal basis of {u : A u = 0, pads 0} and u0 ← the least-norm
    solution of A u = rhs, from one Householder QR Aᵀ = QR on the real columns of A:
    Z = the last dim columns of Q, u0 = Q₁R₁⁻ᵀ rhs (only those columns of Q are formed).
    Returns dim, or −1 when the rows are not independent (a pivot ≤ 1e-12 of A's largest
    entry, the rule of :func:`grasp_forces.kernels.null_space`). ``real`` (4k ints), M (4k × r)
    and X (4k × 4k) are scratch; the reflectors are kept in M below its diagonal and in X."""
    k = models.shape[0]
    m = 0
    for i in range(k):
        for j in range(U):
            if j == 0 or (models[i] == K.PCWF and j < 3) or models[i] == K.SF:
                real[m] = U * i + j
                m += 1
    if r > m:
        return -1
    scale = 0.0
    for c in range(m):
        for i in range(r):
            M[c, i] = A[i, real[c]]
            scale = max(scale, abs(M[c, i]))
    dim = m - r
    # Reflector j (a unit vector v, zero above j) in column dim + 1 + j of X.
    for j in range(r):
        norm = 0.0
        for c in range(j, m):
            norm += M[c, j] * M[c, j]
        norm = math.sqrt(norm)
        if not norm > 1e-12 * scale:
            return -1
        alpha = -norm if M[j, j] >= 0.0 else norm
        v = dim + 1 + j
        X[j, v] = M[j, j] - alpha
        length = X[j, v] * X[j, v]
        for c in range(j + 1, m):
            X[c, v] = M[c, j]
            length += M[c, j] * M[c, j]
        length = 1.0 / math.sqrt(length)
        for c in range(j, m):
            X[c, v] *= length
        for col in range(j, r):
            total = 0.0
            for c in range(j, m):
                total += X[c, v] * M[c, col]
            for c in range(j, m):
                M[c, col] -= 2.0 * X[c, v] * total
    # Columns 0 … dim − 1 of X: e_{r + l}; column dim: [R₁⁻ᵀ rhs; 0]; then H_0 ⋯ H_{r−1} on each.
    for l in range(dim + 1):
        for c in range(m):
            X[c, l] = 0.0
    for l in range(dim):
        X[r + l, l] = 1.0
    for i in range(r):
        total = rhs[i]
        for l in range(i):
            total -= M[l, i] * X[l, dim]
        X[i, dim] = total / M[i, i]
    for j in range(r - 1, -1, -1):
        v = dim + 1 + j
        for l in range(dim + 1):
            total = 0.0
            for c in range(j, m):
                total += X[c, v] * X[c, l]
            for c in range(j, m):
                X[c, l] -= 2.0 * X[c, v] * total
    for c in range(u0.shape[0]):
        u0[c] = 0.0
        for l in range(dim):
            Z[c, l] = 0.0
    for c in range(m):
        u0[real[c]] = X[c, dim]
        for l in range(dim):
            Z[real[c], l] = X[c, l]
    return dim


@njit(cache=True, error_model="numpy")
def cone_rows(models, mu, f_max, cap, cones):
    """The cone offsets of the rows of :func:`conic_rows` (one cone per contact: (a, v) of its
    model, then one ray per finite f_max and one for a finite cap) into ``cones``; returns
    (rows, cones)."""
    k = models.shape[0]
    rows, n_cones = 0, 0
    for i in range(k):
        cones[n_cones] = rows
        rows += 1 if models[i] == K.FP else (3 if models[i] == K.PCWF else 4)
        n_cones += 1
    for i in range(k):
        if f_max[i] < math.inf:
            cones[n_cones] = rows
            rows += 1
            n_cones += 1
    if cap < math.inf:
        cones[n_cones] = rows
        rows += 1
        n_cones += 1
    cones[n_cones] = rows
    return rows, n_cones


@njit(cache=True, error_model="numpy")
def conic_rows(u0, Z, dim, with_t, cap, models, mu, f_max, h, MT):
    """s = h + M z for u = u0 + Z y (z = (y, t) ``with_t``): per contact (a − t, v), then
    f_max − a/μ_a − t ≥ 0 where f_max is finite and cap − t ≥ 0 where ``cap`` is, in the
    order of :func:`cone_rows`; returns the length of z."""
    k = models.shape[0]
    n = dim + 1 if with_t else dim
    row = 0
    for i in range(k):
        b = U * i
        for j in range(1 if models[i] == K.FP else (3 if models[i] == K.PCWF else 4)):
            h[row] = u0[b + j]
            for l in range(dim):
                MT[l, row] = Z[b + j, l]
            if with_t:
                MT[dim, row] = -1.0 if j == 0 else 0.0
            row += 1
    for i in range(k):
        if f_max[i] < math.inf:
            m = K.mu_a(models[i], mu[i])
            h[row] = f_max[i] - u0[U * i] / m
            for l in range(dim):
                MT[l, row] = -Z[U * i, l] / m
            if with_t:
                MT[dim, row] = -1.0
            row += 1
    if cap < math.inf:
        h[row] = cap
        for l in range(dim):
            MT[l, row] = 0.0
        MT[dim, row] = -1.0
    return n


@njit(cache=True, error_model="numpy")
def _project(u, Z, dim, y):
    """u ← Z Zᵀu, its projection onto the span of Z's dim orthonormal columns (y: scratch)."""
    for l in range(dim):
        total = 0.0
        for c in range(u.shape[0]):
            total += Z[c, l] * u[c]
        y[l] = total
    for c in range(u.shape[0]):
        total = 0.0
        for l in range(dim):
            total += Z[c, l] * y[l]
        u[c] = total


@njit(cache=True, error_model="numpy")
def combine(u0, Z, dim, y, u):
    """u ← u0 + Z y."""
    for c in range(u.shape[0]):
        total = u0[c]
        for l in range(dim):
            total += Z[c, l] * y[l]
        u[c] = total


@njit(cache=True, error_model="numpy", fastmath=FMA)
def dual_rows(A, rows, models, mu, cones, h, MT, c):
    """The margin program's dual data (docs/grasp_forces.md, "Batch evaluation"). With e = 1
    at every a, n = 1/μ_a there (Σ f_n = nᵀu) and ν = nᵀe, the margin max t over u = x + t e,
    x in the cones, A_G u = 0 (A's first ``rows`` rows) and nᵀu = 1 is
    1/ν − min (n/ν)ᵀx over x in the cones with Ã x = b̃, Ã = A_G(I − e nᵀ/ν), b̃ = −A_G e/ν:
    the dual of min b̃ᵀz subject to s = n/ν + Ãᵀz in the cones, whose z = 0 is strictly
    feasible. In the cone rows of :func:`conic_rows` (offsets ``cones``): MT ← Ã with unit
    rows, c ← b̃ scaled alike, h ← n/ν. Returns 1/ν, or NaN when a row of Ã vanishes (to
    DUAL_PIVOT of A_G's row: the normal-force sum lies in the span of G's rows)."""
    k = models.shape[0]
    nu = 0.0
    for i in range(k):
        nu += 1.0 / K.mu_a(models[i], mu[i])
    h[: cones[k]] = 0.0
    for i in range(k):
        h[cones[i]] = 1.0 / (K.mu_a(models[i], mu[i]) * nu)
    for j in range(rows):
        g = raw2 = 0.0
        for i in range(k):
            g += A[j, U * i]
            for a in range(cones[i + 1] - cones[i]):
                raw2 += A[j, U * i + a] * A[j, U * i + a]
        norm2 = 0.0
        for i in range(k):
            lo = cones[i]
            for a in range(cones[i + 1] - lo):
                value = A[j, U * i + a]
                if a == 0:
                    value -= g * h[lo]
                MT[j, lo + a] = value
                norm2 += value * value
        if not norm2 > DUAL_PIVOT * DUAL_PIVOT * raw2:
            return math.nan
        f = 1.0 / math.sqrt(norm2)
        for col in range(cones[k]):
            MT[j, col] *= f
        c[j] = -g / nu * f
    return 1.0 / nu


# --- starts ---------------------------------------------------------------------------------
@njit(cache=True)
def squeeze_internal(start, u_p, u_int, t_int, models, mu, f_max, no_limits):
    """start ← u_p + s u_int, u_int an internal force t_int > 0 inside every cone: the cones'
    slack is superadditive, so s > −slack(u_p)/t_int is strictly inside them; from twice that,
    s doubles while Φ decreases (f_max may end it). False when no such s keeps f_n < f_max."""
    size = start.shape[0]
    slack = K.min_slack(u_p, 0.0, models, mu, no_limits, math.inf)
    largest_p, largest_i = 0.0, 0.0
    for c in range(size):
        largest_p = max(largest_p, abs(u_p[c]))
        largest_i = max(largest_i, abs(u_int[c]))
    s = max(2.0 * max(-slack, 0.0) / t_int, 1e-3 * (1.0 + largest_p) / largest_i)
    best, best_s = math.inf, 0.0
    for _ in range(80):
        for c in range(size):
            start[c] = u_p[c] + s * u_int[c]
        phi = K.phi_value(start, models, mu, f_max)
        if not phi < best:
            break
        best, best_s = phi, s
        s *= 2.0
    if best == math.inf:
        return False
    for c in range(size):
        start[c] = u_p[c] + best_s * u_int[c]
    return True


# --- the batch loop -------------------------------------------------------------------------
@njit(cache=True)
def unlimited(f_max):
    """Whether no contact has a finite f_max."""
    for value in f_max:
        if value < math.inf:
            return False
    return True


@njit(cache=True)
def ipm_workspace(k):
    """Scratch of :func:`conic_ipm` for up to k soft-finger contacts with f_max: (h, Mᵀ, c,
    cone offsets, z, V, W⁻¹Mᵀ, H, N), then that of :func:`null_space_qr`."""
    rows, n = 5 * k + 1, U * k + 1
    return (
        np.zeros(rows),
        np.zeros((n, rows)),
        np.zeros(n),
        np.zeros(2 * k + 2, dtype=np.int64),
        np.zeros(n),
        np.zeros((12, rows)),
        np.zeros((n, rows)),
        np.zeros((n, n)),
        np.zeros((4, n)),
        np.zeros(U * k, dtype=np.int64),
        np.zeros((U * k, 7)),
        np.zeros((U * k, U * k + 8)),
    )


@njit(cache=True)
def barrier_workspace(k):
    """Scratch of :func:`grasp_forces.kernels.barrier_solve` for k contacts, in its order."""
    size = U * k
    return (
        np.zeros(size),
        np.zeros((k, U, U)),
        np.zeros(size),
        np.zeros(size),
        np.zeros(size),
        np.zeros((size, size + 1)),
        np.zeros((size, size)),
        np.zeros((size + 1, size + 1)),
        np.zeros(size + 1),
        np.zeros((U, size + 1)),
    )


@njit(cache=True)
def _below(u, models, mu, f_max, cap):
    """A t strictly below every cone slack of u and below ``cap`` (the rule of kernels._start)."""
    slack = K.min_slack(u, 0.0, models, mu, f_max, cap)
    return _below_slack(slack, _largest(u), cap)


@njit(cache=True, inline="always")
def _below_slack(slack, largest, cap):
    """:func:`_below` from the smallest slack and the largest |entry| of the point."""
    return slack - 0.5 * abs(slack) - 1e-3 * (largest + (0.0 if cap == math.inf else cap) + 1e-300)


@njit(cache=True, inline="always")
def _largest(x):
    largest = 0.0
    for value in x:
        largest = max(largest, abs(value))
    return largest


@njit(cache=True, inline="always")
def _max_shift(u0, Z, dim, t0, cap, models, mu, f_max, abs_tol, rel_tol, stop, decide, ipm_ws):
    """max t over u = u0 + Z y with every cone shifted by t (and t ≤ ``cap``): the program of
    :func:`conic_rows` solved by :func:`conic_ipm` from (y, t) = (0, t0), with its tolerances
    and stop (``stop``, ``decide``). Returns (status, gap); z = (y, t) is ``ipm_ws[4]``."""
    h, MT, c, cones, z, V, WMT, H, N = ipm_ws[:9]
    m_c, n_cones = cone_rows(models, mu, f_max, cap, cones)
    n = conic_rows(u0, Z, dim, True, cap, models, mu, f_max, h, MT)
    z[:n] = 0.0
    c[:n] = 0.0
    z[dim] = t0
    c[dim] = -1.0
    identity_start(MT, c, n, m_c, cones, n_cones, V)
    status, _, gap = conic_ipm(
        z,
        n,
        h,
        m_c,
        MT,
        c,
        0.0,
        cones,
        n_cones,
        abs_tol,
        rel_tol,
        stop,
        decide,
        IPM_MAX_ITER,
        V,
        WMT,
        H,
        N,
    )
    return status, gap


@njit(cache=True)
def _feasible_start(start, A, r, w_r, models, mu, f_max, scale, ipm_ws, Z):
    """start ← u with A u = w_r strictly inside every cone and below f_max: phase one by the
    interior-point method on max t (every cone shifted by t, t ≤ ``scale`` = 1 + ‖w‖),
    stopped at the first iterate with t > CLOSURE_TOL · scale. Returns (status, bound):
    OPTIMAL (found), INFEASIBLE with the proven bound max t ≤ bound, or ERROR (not decided)."""
    real, Mq, X, z = ipm_ws[9], ipm_ws[10], ipm_ws[11], ipm_ws[4]
    dim = null_space_qr(A, r, w_r, models, Z, start, real, Mq, X)
    if dim < 0:
        return K.ERROR, math.nan
    t0 = _below(start, models, mu, f_max, scale)
    status, gap = _max_shift(
        start, Z, dim, t0, scale, models, mu, f_max, 0.0, 0.0, -K.CLOSURE_TOL * scale, True, ipm_ws
    )
    if status == K.OPTIMAL:
        combine(start, Z, dim, z, start)
    return status, z[dim] + gap


@njit(cache=True, error_model="numpy", inline="always", fastmath=FMA)
def _centred_start(h, MT, rows, m_c, cones, n_cones, x, L, z, target, y):
    """z ← the least-squares z with s = h + Mz nearest DUAL_CENTRING·μ x⁻¹ (x⁻¹ the cones'
    inverse of the dual start x, μ = hᵀx per cone: where s·x would be on the central path),
    when that s lies strictly inside the cones; else z = 0. L: the Cholesky factor of MᵀM
    (from the least-norm x); target, y: scratch."""
    mu = 0.0
    for i in range(m_c):
        mu += h[i] * x[i]
    mu *= DUAL_CENTRING / n_cones
    for i in range(n_cones):
        lo, hi = cones[i], cones[i + 1]
        det = x[lo] * x[lo]
        for j in range(lo + 1, hi):
            det -= x[j] * x[j]
        f = mu / det if det > 0.0 else 0.0  # (x is strictly inside: det > 0 but for rounding)
        target[lo] = f * x[lo] - h[lo]
        for j in range(lo + 1, hi):
            target[j] = -f * x[j] - h[j]
    for j in range(rows):
        total = 0.0
        for i in range(m_c):
            total += MT[j, i] * target[i]
        y[j] = total
    K.cholesky_solve(L, rows, y)
    inside = True
    for i in range(n_cones):
        lo, hi = cones[i], cones[i + 1]
        a = h[lo]
        for j in range(rows):
            a += MT[j, lo] * y[j]
        norm2 = 0.0
        for l in range(lo + 1, hi):
            b = h[l]
            for j in range(rows):
                b += MT[j, l] * y[j]
            norm2 += b * b
        inside = inside and a > math.sqrt(norm2)
    for j in range(rows):
        z[j] = y[j] if inside else 0.0


@njit(cache=True, inline="always")
def _dual_margin(u, A, rows, models, mu, no_limits, verdict_only, ipm_ws):
    """The margin by the dual program of :func:`dual_rows`, from the dual at the least-norm x
    with Ã x = b̃ shifted into the cones along e (Ã e = 0) and z from :func:`_centred_start`
    (z = 0, s = n/ν, where that is not inside the cones): the interior-point
    method's value bounds the margin from above, value − gap from below. Returns (status,
    bound): OPTIMAL with the lower bound (``verdict_only``: once it exceeds CLOSURE_TOL) and
    u ← the internal force x + t e of the last dual iterate (t: Σ f_n = 1); INFEASIBLE
    (``verdict_only``) with an upper bound < CLOSURE_TOL; ERROR where it did not decide, and
    where the rows or the margin fail the tests of DUAL_PIVOT and DUAL_BAND."""
    h, MT, c, cones, z, V, WMT, H, N = ipm_ws[:9]
    k = models.shape[0]
    m_c, n_cones = cone_rows(models, mu, no_limits, math.inf, cones)
    offset = dual_rows(A, rows, models, mu, cones, h, MT, c)
    x = V[LAM, :m_c]
    if not (offset > 0.0 and K.least_norm(MT, rows, c, H, N[INV_D], x)):
        return K.ERROR, math.nan
    for j in range(rows):
        if not H[j, j] >= DUAL_PIVOT:
            return K.ERROR, math.nan
    slack = math.inf
    for i in range(n_cones):
        lo, hi = cones[i], cones[i + 1]
        norm2 = 0.0
        for j in range(lo + 1, hi):
            norm2 += x[j] * x[j]
        slack = min(slack, x[lo] - math.sqrt(norm2))
    # 1/ν sets the shift's scale where the least-norm x vanishes (b̃ = 0, a symmetric grasp).
    t0 = _below_slack(slack, _largest(x) + offset, math.inf)
    for i in range(n_cones):
        x[cones[i]] -= t0
    _centred_start(h, MT, rows, m_c, cones, n_cones, x, H, z, V[RHO], N[DZ])
    status, _, gap = conic_ipm(
        z,
        rows,
        h,
        m_c,
        MT,
        c,
        offset,
        cones,
        n_cones,
        MARGIN_ABS,
        MARGIN_REL,
        K.CLOSURE_TOL,
        verdict_only,
        IPM_MAX_ITER,
        V,
        WMT,
        H,
        N,
    )
    value = offset
    for j in range(rows):
        value += c[j] * z[j]
    # No margin exceeds 1/ν (t ≤ every a, Σ a/μ_a = 1); the proven interval [value − gap,
    # value] must clear the band about 0, where the null-space program decides.
    if not (value - gap <= offset and (value - gap > DUAL_BAND or value < -DUAL_BAND)):
        return K.ERROR, math.nan
    if verdict_only and status == K.OPTIMAL:  # the value: a bound below the threshold
        return K.INFEASIBLE, value
    if status != (K.INFEASIBLE if verdict_only else K.OPTIMAL):
        return K.ERROR, math.nan
    t, row = 1.0, 0
    for i in range(k):
        b = U * i
        u[b + 1 : b + U] = 0.0
        for a in range(K.X_DIMS[models[i]]):
            u[b + a] = V[LAM, row]
            row += 1
        t -= u[b] / K.mu_a(models[i], mu[i])
    for i in range(k):
        u[U * i] += t * offset
    return K.OPTIMAL, value - gap


# Inlined into the batch loop: measured faster than a call that passes its 22 scratch arrays.
@njit(cache=True, inline="always")
def _margin(u, u0, A, r, rhs, models, mu, no_limits, verdict_only, ipm_ws, barrier_ws):
    """The internal-force margin max t (A u = rhs: G's r − 1 rows = 0, then Σ f_n = 1; cones
    shifted by t), u ← an internal force attaining it: the interior-point method on the
    smaller of two equivalent programs — the dual one of :func:`_dual_margin` (r − 1
    variables) or max t in null-space coordinates (m − r + 1 variables, m cone rows) — then
    the barrier method where it fails. A lower bound within the tolerance of the optimum;
    −inf when no u has A u = rhs, NaN when no method converged. ``no_limits``: k infs.
    ``verdict_only``: the interior-point method stops at the first proof of either side of
    CLOSURE_TOL and returns that proof's bound: a lower bound > CLOSURE_TOL (u ← its
    internal force) or an upper bound ≤ CLOSURE_TOL on max t."""
    m = 0
    for i in range(models.shape[0]):
        m += K.X_DIMS[models[i]]
    if 2 * (r - 1) <= m:
        status, bound = _dual_margin(u, A, r - 1, models, mu, no_limits, verdict_only, ipm_ws)
        if status != K.ERROR:
            return bound
    Z = barrier_ws[5]
    real, Mq, X, z = ipm_ws[9], ipm_ws[10], ipm_ws[11], ipm_ws[4]
    dim = null_space_qr(A, r, rhs, models, Z, u0, real, Mq, X)
    if dim < 0:
        return -math.inf
    t0 = _below(u0, models, mu, no_limits, math.inf)
    status, gap = _max_shift(
        u0,
        Z,
        dim,
        t0,
        math.inf,
        models,
        mu,
        no_limits,
        MARGIN_ABS,
        MARGIN_REL,
        -K.CLOSURE_TOL,
        verdict_only,
        ipm_ws,
    )
    if status == K.OPTIMAL:
        combine(u0, Z, dim, z, u)
        return z[dim]
    if verdict_only and status == K.INFEASIBLE:
        return z[dim] + gap
    u[:] = u0
    tau = K.barrier_degree(models, no_limits, False) / (abs(t0) + 1e-3)
    status, t, _, _ = K.barrier_solve(
        u,
        t0,
        A,
        r,
        rhs,
        models,
        mu,
        no_limits,
        math.inf,
        math.inf,
        K.MARGIN,
        tau,
        K.CLOSURE_TOL,
        MARGIN_ABS,
        MARGIN_REL,
        K.BARRIER_MAX_NEWTON,
        *barrier_ws,
    )
    return t if status == K.OPTIMAL else math.nan


@njit(cache=True)
def _min_normal(u, start, A, r, w_r, models, mu, f_max, ipm_ws, barrier_ws):
    """min Σ f_n with A u = w_r from the strictly feasible ``start``, u ← the forces: the
    interior-point method, the barrier method where it fails. Returns the status."""
    Z = barrier_ws[5]
    h, MT, c, cones, z, V, WMT, H, N, real, Mq, X = ipm_ws
    dim = null_space_qr(A, r, w_r, models, Z, u, real, Mq, X)
    if dim < 0:
        return K.INFEASIBLE
    if dim == 0:  # the one solution of A u = w_r
        u[:] = start
        return K.OPTIMAL
    m_c, n_cones = cone_rows(models, mu, f_max, math.inf, cones)
    n = conic_rows(start, Z, dim, False, math.inf, models, mu, f_max, h, MT)
    for j in range(n):
        z[j] = 0.0
        total = 0.0
        for i in range(models.shape[0]):
            total += Z[U * i, j] / K.mu_a(models[i], mu[i])
        c[j] = total
    identity_start(MT, c, n, m_c, cones, n_cones, V)
    status, _, _ = conic_ipm(
        z,
        n,
        h,
        m_c,
        MT,
        c,
        K.normal_sum(start, models, mu),
        cones,
        n_cones,
        0.0,
        VALUE_REL,
        math.nan,
        False,
        IPM_MAX_ITER,
        V,
        WMT,
        H,
        N,
    )
    if status == K.OPTIMAL:
        combine(start, Z, dim, z, u)
        return status
    u[:] = start
    value = K.normal_sum(u, models, mu) + 1e-300
    status, _, _, _ = K.barrier_solve(
        u,
        0.0,
        A,
        r,
        w_r,
        models,
        mu,
        f_max,
        math.inf,
        math.inf,
        K.MIN_NORMAL,
        K.barrier_degree(models, f_max, False) / abs(value),
        0.0,
        0.0,
        VALUE_REL,
        K.BARRIER_MAX_NEWTON,
        *barrier_ws,
    )
    return status


@njit(cache=True, error_model="numpy")
def phi_newton(u, Z, dim, models, mu, f_max, tol, first, max_iter, phi, ws):
    """Damped Newton on Φ over u + null(A) from a strictly feasible u (overwritten; ``phi``
    = Φ(u)): the
    iteration, line search and stop of :func:`grasp_forces.kernels.bhm_newton`, the step
    from the reduced system (ZᵀHZ) y = Zᵀ∇Φ in the orthonormal basis Z (dim columns) in
    place of the KKT system (the same step on A u = w, a dim × dim Cholesky instead of a
    (4k + r)² LU). Returns (status, iterations, Φ); ``ws`` is the barrier workspace."""
    g, H, d, trial, Hz, gz, T = ws[0], ws[1], ws[3], ws[4], ws[7], ws[8], ws[9]
    size = u.shape[0]
    for iteration in range(first, max_iter + 1):
        K.phi_derivatives(u, models, mu, f_max, g, H)
        for j in range(dim):
            total = 0.0
            for c in range(size):
                total += Z[c, j] * g[c]
            gz[j] = total
            for l in range(j + 1):
                Hz[j, l] = 0.0
        for i in range(models.shape[0]):
            b = U * i
            for a in range(U):
                for j in range(dim):
                    total = 0.0
                    for e in range(U):
                        total += H[i, a, e] * Z[b + e, j]
                    T[a, j] = total
            for j in range(dim):
                for l in range(j + 1):
                    total = 0.0
                    for a in range(U):
                        total += Z[b + a, j] * T[a, l]
                    Hz[j, l] += total
        if not K.cholesky(Hz, dim):
            return K.ERROR, iteration, K.phi_value(u, models, mu, f_max)
        K.cholesky_solve(Hz, dim, gz)
        decrement = 0.0
        for c in range(size):
            total = 0.0
            for j in range(dim):
                total += Z[c, j] * gz[j]
            d[c] = total
            decrement += g[c] * total
        converged = K.newton_stopped(decrement, tol, phi, u, models, mu, f_max)
        d_max, u_max = 0.0, 0.0
        for c in range(size):
            d_max = max(d_max, abs(d[c]))
            u_max = max(u_max, abs(u[c]))
        step_scale = d_max / (1.0 + u_max)
        step = 1.0
        while True:
            for c in range(size):
                trial[c] = u[c] - step * d[c]
            phi_trial = K.phi_value(trial, models, mu, f_max)
            if phi_trial < math.inf and (
                (converged and step == 1.0)
                or K.phi_change(u, trial, models, mu, f_max) <= -K.ARMIJO * step * decrement
            ):
                break
            step *= 0.5
            if step * step_scale < K.MIN_STEP:
                return K.ERROR, iteration, phi
        u[:] = trial
        phi = phi_trial
        if converged and step == 1.0:
            return K.OPTIMAL, iteration, phi
    return K.MAX_ITER, max_iter, phi


@njit(cache=True)
def _bhm(u, start, Z, dim, models, mu, f_max, ws):
    """Newton on Φ from ``start`` (Z: a basis of null(A), dim columns): solve()'s stopping
    rule at BHM_TOL, then on to BHM_FINAL_TOL (one more quadratically convergent step). Returns (status, iterations, Φ); u holds the forces."""
    u[:] = start
    phi = K.phi_value(u, models, mu, f_max)
    if dim <= 0:  # the one solution of A u = w (or dependent rows: an error)
        return (K.OPTIMAL if dim == 0 else K.ERROR), 0, phi
    status, iterations, phi = phi_newton(
        u, Z, dim, models, mu, f_max, BHM_TOL, 1, BHM_MAX_ITER, phi, ws
    )
    if status == K.OPTIMAL:
        status, iterations, phi = phi_newton(
            u, Z, dim, models, mu, f_max, BHM_FINAL_TOL, iterations + 1, BHM_MAX_ITER, phi, ws
        )
    return status, iterations, phi


@njit(cache=True)
def evaluate_batch(
    positions,
    normals,
    models,
    mu,
    mu_t,
    f_max,
    wrenches,
    do_bhm,
    do_min_normal,
    verdict_only,
    rank,
    margin,
    sigma,
    bhm_x,
    bhm_status,
    bhm_iterations,
    bhm_phi,
    mn_x,
    mn_status,
    mn_value,
):
    """The loop of :func:`grasp_forces.batch.evaluate` over N grasps (outputs written in place;
    ``verdict_only``: the margins as the bounds of :func:`_margin`, for calls without forces).

    A force status of :data:`~grasp_forces.kernels.ERROR` also marks a row whose feasibility
    is within :data:`DECIDED` of the boundary: the caller solves it per grasp."""
    n_grasps, k = positions.shape[0], positions.shape[1]
    size = U * k
    m = 0
    for i in range(k):
        m += K.X_DIMS[models[i]]
    frames = np.zeros((k, 3, 3))
    G, G_u, B = np.zeros((6, m)), np.zeros((6, size)), np.zeros((7, max(m, 6)))
    singular, J = np.zeros(6), np.zeros((6, 6))
    A = np.zeros((7, size))
    rhs, w_r = np.zeros(7), np.zeros(6)
    u, u0, u_p, u_int, start = (
        np.zeros(size),
        np.zeros(size),
        np.zeros(size),
        np.zeros(size),
        np.zeros(size),
    )
    S, lam = np.zeros((7, 7)), np.zeros(7)
    ipm_ws = ipm_workspace(k)
    barrier_ws = barrier_workspace(k)
    no_limits = np.full(k, math.inf)
    Z = barrier_ws[5]
    for n in range(n_grasps):
        largest = 0.0
        for i in range(k):
            K.default_frame(normals[n, i, 0], normals[n, i, 1], normals[n, i, 2], frames[i])
            p = positions[n, i]
            largest = max(largest, math.sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]))
        K.grasp_maps(positions[n], frames, models, mu[n], mu_t[n], G, G_u)
        w = wrenches[n]
        r, unreachable, sigma[n] = _rows(
            G, G_u, largest if largest > 0.0 else 1.0, B, singular, J, A, w, w_r
        )
        rank[n] = r
        # The internal-force margin: max t, G x = 0, Σ f_n = 1, every cone shifted by t.
        A[r, :] = 0.0
        for i in range(k):
            A[r, U * i] = 1.0 / K.mu_a(models[i], mu[n, i])
        rhs[:r] = 0.0
        rhs[r] = 1.0
        t = _margin(
            u_int, u0, A, r + 1, rhs, models, mu[n], no_limits, verdict_only, ipm_ws, barrier_ws
        )
        margin[n] = t
        closure = r == 6 and t > K.CLOSURE_TOL
        if not (do_bhm or do_min_normal):
            continue
        scale = 1.0 + math.sqrt(
            w[0] ** 2 + w[1] ** 2 + w[2] ** 2 + w[3] ** 2 + w[4] ** 2 + w[5] ** 2
        )
        band = DECIDED * scale
        if unreachable > 1e2 * CHECK_TOL * scale:
            found = K.INFEASIBLE
        elif unreachable > 1e-2 * CHECK_TOL * scale:
            found = K.ERROR
        else:
            found = K.ERROR
            # Force closure: the least-norm forces squeezed along the max-margin internal force.
            dim = null_space_qr(A, r, w_r, models, Z, u_p, *ipm_ws[9:]) if t > 0.0 else -1
            if dim >= 0:
                # The internal force exactly in null(G) (the dual margin's is to its residual).
                _project(u_int, Z, dim, start)
                t = K.min_slack(u_int, 0.0, models, mu[n], no_limits, math.inf)
                if t > 0.0 and squeeze_internal(
                    start, u_p, u_int, t, models, mu[n], f_max[n], no_limits
                ):
                    found = K.OPTIMAL
            if found != K.OPTIMAL:
                found, bound = _feasible_start(
                    start, A, r, w_r, models, mu[n], f_max[n], scale, ipm_ws, barrier_ws[5]
                )
                if found != K.OPTIMAL and found != K.INFEASIBLE:
                    found, bound = K.phase_one(
                        start,
                        u,
                        A,
                        r,
                        w_r,
                        models,
                        mu[n],
                        f_max[n],
                        scale,
                        K.CLOSURE_TOL * scale,
                        1.0,
                        S,
                        lam,
                        *barrier_ws,
                    )
                if found != K.OPTIMAL and (found != K.INFEASIBLE or bound > -band):
                    found = K.ERROR
            # Force closure balances every wrench within unlimited forces: a proof otherwise
            # comes from rounding on a grasp at the threshold, and solve() decides.
            if found == K.INFEASIBLE and closure and unlimited(f_max[n]):
                found = K.ERROR
        bhm_x[n, :] = math.nan
        bhm_phi[n] = math.nan
        bhm_status[n] = found
        if found == K.OPTIMAL and do_bhm:
            # A basis of null(A) for Newton (phase one's barrier fallback leaves its own).
            dim = null_space_qr(A, r, w_r, models, Z, u_p, *ipm_ws[9:])
            status, iterations, phi = _bhm(u, start, Z, dim, models, mu[n], f_max[n], barrier_ws)
            bhm_status[n], bhm_iterations[n], bhm_phi[n] = status, iterations, phi
            K.x_from_u(u, models, mu[n], mu_t[n], bhm_x[n])
        mn_status[n] = found
        mn_x[n, :] = math.nan
        mn_value[n] = math.nan
        if found == K.OPTIMAL and do_min_normal:
            mn_status[n] = _min_normal(
                u, start, A, r, w_r, models, mu[n], f_max[n], ipm_ws, barrier_ws
            )
            K.x_from_u(u, models, mu[n], mu_t[n], mn_x[n])
            mn_value[n] = K.normal_sum(u, models, mu[n])
