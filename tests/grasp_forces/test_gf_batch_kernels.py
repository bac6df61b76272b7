"""The compiled pieces of batch evaluation against independent references.

The interior-point method against Clarabel on random second-order-cone programs, the
one-sided Jacobi SVD against LAPACK's, and the QR null space and least-norm
solution against their defining equations and numpy's pseudo-inverse.
"""

import itertools

import clarabel
import numpy as np
import pytest
from scipy import sparse

from grasp_forces import batch_kernels as BK
from grasp_forces import kernels as K

#: Cone sizes of the random programs: three 3-cones, one 4-cone, two rays.
DIMS = (3, 3, 3, 4, 1, 1)


def _interior(rng, dims):
    """A random point strictly inside the product of cones (a > ‖v‖ per cone)."""
    parts = []
    for d in dims:
        v = rng.normal(size=d - 1)
        parts.append(np.concatenate(([np.linalg.norm(v) + rng.uniform(0.1, 1.0)], v)))
    return np.concatenate(parts)


def _clarabel(c, h, M, dims):
    """min cᵀz s.t. h + M z ∈ K by Clarabel: A z + s = b with A = −M, b = h."""
    cones = [clarabel.NonnegativeConeT(1) if d == 1 else clarabel.SecondOrderConeT(d) for d in dims]
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = 1e-11
    n = M.shape[1]
    solver = clarabel.DefaultSolver(
        sparse.csc_matrix((n, n)), c, sparse.csc_matrix(-M), h, cones, settings
    )
    solution = solver.solve()
    assert str(solution.status) == "Solved"
    return solution.obj_val


def _ipm(z, h, M, c, dims, decide=np.nan, decide_only=False, V=None, N=None):
    """conic_ipm on these data; V and N (its vector scratch) may be passed to be read back."""
    m_c, n = M.shape
    cones = np.concatenate(([0], np.cumsum(dims))).astype(np.int64)
    V = np.zeros((12, m_c)) if V is None else V
    N = np.zeros((4, n)) if N is None else N
    WMT, H = np.zeros((n, m_c)), np.zeros((n, n))
    MT = np.ascontiguousarray(M.T)
    BK.identity_start(MT, c, n, m_c, cones, len(dims), V)
    return BK.conic_ipm(
        z,
        n,
        h,
        m_c,
        MT,
        c,
        0.0,
        cones,
        len(dims),
        0.0,
        1e-10,
        decide,
        decide_only,
        BK.IPM_MAX_ITER,
        V,
        WMT,
        H,
        N,
    )


def _random_program(seed):
    """A bounded program (c = Mᵀλ₀, λ₀ inside the cones) with z = 0 strictly feasible."""
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(sum(DIMS), 5))
    h = _interior(rng, DIMS)
    return h, M, M.T @ _interior(rng, DIMS)


@pytest.mark.parametrize("seed", range(40))
def test_interior_point_method_matches_clarabel(seed):
    """Converged, the optimum of Clarabel at a feasible point, with the certificate the
    reported accuracy rests on: the kept s and dual residual equal h + Mz and c − Mᵀλ
    computed afresh, λ lies in the (self-dual) cones, and the residual and the duality gap
    meet the stopping rule. Else a breakdown reported as ERROR (the batch then solves the
    row by the barrier method), never a wrong optimum."""
    h, M, c = _random_program(seed)
    m_c, n = M.shape
    z = np.zeros(n)
    V, N = np.zeros((12, m_c)), np.zeros((4, n))
    status, iterations, gap = _ipm(z, h, M, c, DIMS, V=V, N=N)
    assert status in (K.OPTIMAL, K.ERROR) and iterations < BK.IPM_MAX_ITER
    if status == K.ERROR:
        return
    s, lam = V[BK.S_], V[BK.LAM]
    r_d = c - M.T @ lam
    np.testing.assert_allclose(s, h + M @ z, rtol=0, atol=1e-12 * (1 + np.abs(h).max()))
    np.testing.assert_allclose(N[BK.RD], r_d, rtol=0, atol=1e-12 * (1 + np.abs(c).max()))
    assert np.abs(r_d).max() <= BK.IPM_DUAL_TOL * (1 + np.abs(c).max() + np.abs(lam).max())
    offsets = np.cumsum((0, *DIMS))
    for lo, hi in itertools.pairwise(offsets):
        assert lam[lo] >= np.linalg.norm(lam[lo + 1 : hi])
    # sᵀλ sums terms of both signs: its rounding is relative to |s|ᵀ|λ|.
    assert gap == pytest.approx(
        s @ lam + abs(r_d @ z), rel=0, abs=1e-12 * (np.abs(s) @ np.abs(lam))
    )
    assert gap <= 1e-10 * abs(c @ z)
    reference = _clarabel(c, h, M, DIMS)
    assert c @ z == pytest.approx(reference, rel=1e-8, abs=1e-9)
    assert c @ z >= reference - 1e-9 * (1 + abs(reference))  # a feasible point: not below
    s = h + M @ z
    for lo, hi in itertools.pairwise(offsets):
        assert s[lo] >= np.linalg.norm(s[lo + 1 : hi])


def test_interior_point_method_rarely_breaks_down():
    """Near the optimum the dual residual can stall on the directions' rounding error (W⁻² is
    ill-conditioned) and the method stop with ERROR: on at most 3 of 40 random programs."""
    failures = 0
    for seed in range(40):
        h, M, c = _random_program(seed)
        status, _, _ = _ipm(np.zeros(M.shape[1]), h, M, c, DIMS)
        failures += status != K.OPTIMAL
    assert failures <= 3


def test_decide_only_stops_at_the_first_iterate_past_the_threshold():
    """max t with t ≤ 1 and (a − t, v) in the cone: the optimum is t = 1 (cap); deciding
    t > 0.5 stops at a feasible iterate with t > 0.5 without converging; deciding t > 2
    proves t* ≤ 2 (INFEASIBLE, with a gap that bounds t*)."""
    dims = (3, 1)
    # z = (y, t); s = (2 + y₁ − t, y₁, y₂) and 1 − t.
    M = np.array([[1.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]])
    h = np.array([2.0, 0.0, 0.0, 1.0])
    c = np.array([0.0, 0.0, -1.0])
    z = np.array([0.0, 0.0, -1.0])
    status, _, _ = _ipm(z, h, M, c, dims, decide=-0.5, decide_only=True)
    assert status == K.OPTIMAL and 0.5 < z[2] <= 1.0
    z = np.array([0.0, 0.0, -1.0])
    status, _, gap = _ipm(z, h, M, c, dims, decide=-2.0, decide_only=True)
    # The gap bounds t* to first order in the dual residual (≤ IPM_DUAL_TOL times its scale).
    assert status == K.INFEASIBLE and z[2] + gap <= 2.0 and z[2] + gap >= 1.0 - 10 * BK.IPM_DUAL_TOL


@pytest.mark.parametrize("seed", range(5))
def test_jacobi_svd_matches_lapack(seed):
    """Random 6 × m maps, some ill-conditioned (a row scaled down) or of rank < 6, moments
    scaled by 1/L: LAPACK's singular values, and J orthogonal with J G_s = diag(s) Vᵀ (rows
    orthogonal, of norms s)."""
    rng = np.random.default_rng(seed)
    for m, rank in ((6, 6), (9, 6), (12, 6), (18, 6), (12, 4), (3, 3)):
        G = rng.normal(size=(6, rank)) @ rng.normal(size=(rank, m))
        G[rng.integers(6)] *= 10.0 ** -rng.uniform(0, 4)
        scale = rng.uniform(0.01, 1.0)
        G_s = G * np.r_[np.ones(3), np.full(3, 1 / scale)][:, None]
        reference = np.linalg.svd(G_s, compute_uv=False)
        s, J = np.zeros(6), np.zeros((6, 6))
        BK.jacobi_svd(G, scale, np.zeros((7, max(m, 6))), s, J, True)
        s = np.sort(s)[::-1]
        assert s[:rank] == pytest.approx(reference[:rank], rel=1e-10)
        assert np.all(s[rank:] <= 1e-14 * reference[0])
        assert np.allclose(J @ J.T, np.eye(6), atol=1e-14)
        rows = J @ G_s
        assert np.allclose(
            rows @ rows.T, np.diag(np.sum(rows * rows, axis=1)), atol=1e-12 * s[0] ** 2
        )
        assert np.sort(np.linalg.norm(rows, axis=1))[::-1] == pytest.approx(
            s, rel=1e-10, abs=1e-14 * s[0]
        )


@pytest.mark.parametrize("model", [K.PCWF, K.SF, K.FP])
def test_null_space_and_least_norm_from_one_qr(model):
    rng = np.random.default_rng(int(model))
    k = 4
    models = np.full(k, model, dtype=np.int64)
    size = K.U * k
    # The real u coordinates: a (and v₁, v₂ for PCWF, v₁ … v₃ for SF) of each contact.
    per_contact = {K.FP: 1, K.PCWF: 3, K.SF: 4}[model]
    real = np.array([i for i in range(size) if i % K.U < per_contact])
    r = min(3, len(real) - 1)
    A = np.zeros((7, size))
    A[:r, real] = rng.normal(size=(r, len(real)))
    rhs = rng.normal(size=7)
    Z, u0 = np.zeros((size, size + 1)), np.zeros(size)
    scratch = (np.zeros(size, dtype=np.int64), np.zeros((size, 7)), np.zeros((size, size + 8)))
    dim = BK.null_space_qr(A, r, rhs, models, Z, u0, *scratch)
    assert dim == len(real) - r
    basis = Z[:, :dim]
    assert np.allclose(basis.T @ basis, np.eye(dim), atol=1e-13)
    assert np.allclose(A[:r] @ basis, 0.0, atol=1e-13)
    pads = np.setdiff1d(np.arange(size), real)
    assert not basis[pads].any() and not u0[pads].any()
    assert np.allclose(u0, np.linalg.pinv(A[:r]) @ rhs[:r], atol=1e-12)
    # Dependent rows: the last a copy of the first.
    A[r] = A[0]
    assert BK.null_space_qr(A, r + 1, rhs, models, Z, u0, *scratch) == -1


@pytest.mark.parametrize(("model", "k"), [(K.PCWF, 4), (K.SF, 3), (K.FP, 7)])
def test_dual_rows_program_has_the_margin_as_its_optimum(model, k):
    """dual_rows' program — min hᵀx over x in the cones with Mᵀ-rows x = c, solved here by
    Clarabel — has 1/ν minus its optimum equal to the per-grasp internal-force margin (an
    SOCP over the forces themselves); its rows annul every a-direction e (Ã e = 0)."""
    from grasp_forces.grasp import Grasp

    rng = np.random.default_rng(10 + model)
    models = np.full(k, model, dtype=np.int64)
    dims = [int(K.X_DIMS[model])] * k
    m_c, size = sum(dims), K.U * k
    closures = 0
    for _ in range(6):
        # Ball grasps with friction; frictionless normals on a ball would meet at its centre.
        normals = rng.normal(size=(k, 3))
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        positions = -0.05 * normals if model != K.FP else 0.05 * rng.normal(size=(k, 3))
        mu, mu_t = rng.uniform(0.3, 1.0, size=k), np.full(k, 0.01)
        frames = np.zeros((k, 3, 3))
        for i in range(k):
            K.default_frame(*normals[i], frames[i])
        G, G_u = np.zeros((6, m_c)), np.zeros((6, size))
        K.grasp_maps(positions, frames, models, mu, mu_t, G, G_u)
        assert np.linalg.matrix_rank(G) == 6
        h, MT, c = np.zeros(m_c), np.zeros((6, m_c)), np.zeros(6)
        offsets = np.cumsum((0, *dims)).astype(np.int64)
        offset = BK.dual_rows(G_u, 6, models, mu, offsets, h, MT, c)
        e = np.zeros(m_c)
        e[offsets[:-1]] = 1.0
        assert np.abs(MT @ e).max() <= 1e-15
        assert np.allclose(np.linalg.norm(MT, axis=1), 1.0, atol=1e-15)
        cones = [
            clarabel.NonnegativeConeT(1) if n == 1 else clarabel.SecondOrderConeT(n) for n in dims
        ]
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-10
        A = sparse.csc_matrix(np.vstack((MT, -np.eye(m_c))))
        b = np.concatenate((c, np.zeros(m_c)))
        solution = clarabel.DefaultSolver(
            sparse.csc_matrix((m_c, m_c)),
            h,
            A,
            b,
            [clarabel.ZeroConeT(6), *cones],
            settings,
        ).solve()
        assert str(solution.status) == "Solved"
        grasp = Grasp.from_arrays(
            positions,
            normals,
            mu=mu,
            model={K.FP: "fp", K.PCWF: "pcwf", K.SF: "sf"}[model],
            torsional_mu=list(mu_t) if model == K.SF else None,
        )
        margin = grasp.internal_force_margin()
        assert offset - solution.obj_val == pytest.approx(margin, rel=1e-7, abs=1e-9)
        closures += margin > 0.0
    assert closures > 0 or model == K.FP
