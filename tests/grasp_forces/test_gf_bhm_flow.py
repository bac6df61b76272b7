"""The flow's barrier metric (docs/bhm.md, "The barrier metric") against its definition.

References: the metric assembled densely from the blocks, M_jl = tr(P⁻¹F_jP⁻¹F_l) (the
Hessian of −log det P) plus 1/(μ s)² on a for an f_max block, inverted with numpy; and the
steepest descent direction from the dense KKT system [[M, G_uᵀ], [G_u, 0]].
"""

from __future__ import annotations

import numpy as np
import pytest

from grasp_forces import Contact, Grasp, solve
from grasp_forces.bhm.flow import barrier_direction, barrier_metric_factor
from grasp_forces.bhm.grasp_data import grasp_data
from grasp_forces.bhm.objective import interior
from grasp_forces.bhm.structure import U_DIM, structure, u_basis


def mixed_grasp() -> Grasp:
    """FP, PCWF and SF contacts on a 5 cm ball, the PCWF one with an f_max."""
    return Grasp(
        [
            Contact([0.05, 0, 0], [-1, 0, 0], model="fp"),
            Contact([0, 0.05, 0], [0, -1, 0], mu=0.6, f_max=40.0),
            Contact([-0.05, 0, 0], [1, 0, 0], mu=0.5, model="sf", torsional_mu=0.004),
            Contact([0, -0.05, 0.01], [0, 1, -0.2], mu=0.8),
        ]
    )


def interior_point(struct, rng, scale: float, margin: float) -> np.ndarray:
    """u with a = scale and ‖v‖ = a − margin per conic contact, v in a random direction."""
    u = np.zeros((struct.k, U_DIM))
    for i, model in enumerate(struct.models):
        u[i, 0] = scale
        if model != "fp":
            size = 2 if model == "pcwf" else 3
            v = rng.normal(size=size)
            u[i, 1 : 1 + size] = (scale - margin) * v / np.linalg.norm(v)
    return u


def dense_metric(struct, u: np.ndarray, f_max) -> np.ndarray:
    """The barrier metric per contact from its definition, on the real coordinates (pads 1)."""
    M = np.zeros((struct.k, U_DIM, U_DIM))
    for i, model in enumerate(struct.models):
        F = u_basis(model)
        B = np.linalg.inv(np.tensordot(u[i], F, axes=1))
        M[i] = np.einsum("pq,jqr,rs,lsp->jl", B, F, B, F)
        M[i][~struct.real[i]] = 0.0
        M[i][:, ~struct.real[i]] = 0.0
        M[i][~struct.real[i], ~struct.real[i]] = 1.0
    for j, i in enumerate(struct.slack_list):
        mu = struct.slack_mu_list[j]
        M[i, 0, 0] += 1.0 / (mu * (f_max[j] - u[i, 0] / mu)) ** 2
    return M


@pytest.mark.parametrize(("scale", "margin"), [(1.0, 0.3), (20.0, 0.5), (1e-3, 2e-4)])
def test_factor_inverts_the_metric_of_its_definition(scale, margin):
    grasp = mixed_grasp()
    struct = structure(grasp.contacts)
    u = interior_point(struct, np.random.default_rng(4), scale, margin)
    f_max = [c.f_max for c in grasp.contacts if c.f_max is not None]
    state = interior(struct, u, f_max)
    assert state is not None
    L, L_inv = barrier_metric_factor(struct, state)
    M = dense_metric(struct, u, f_max)
    real = struct.real[:, :, None] & struct.real[:, None, :]
    for i in range(struct.k):
        identity = np.where(real[i], np.eye(U_DIM), 0.0)
        np.testing.assert_allclose(L[i] @ L[i].T @ M[i] * real[i], identity, atol=1e-9)
        np.testing.assert_allclose(L_inv[i] @ L[i], identity, atol=1e-9)


def test_direction_is_the_steepest_descent_of_the_metric():
    """d of the flow = the solution of [[M, G_uᵀ], [G_u, 0]] [d; λ] = [−∇Φ; 0], and ‖d‖²_M, ‖∇Φ‖²_{M⁻¹}."""
    grasp = mixed_grasp()
    data = grasp_data(grasp)
    struct = data.struct
    start = solve(grasp, [0.5, -0.3, 9.81, 0.01, 0.02, -0.01], "bhm", max_iter=2)
    u = struct.u_from_x(start.x)
    obj = data.objective(None, None)
    state = interior(struct, u, data.f_max_list)
    g = np.asarray(obj.derivatives(u, state, hessian=False)[0])
    L, _ = barrier_metric_factor(struct, state)
    d, norm2, dual2 = barrier_direction(struct, L, g, data.G_u)
    real = struct.real.reshape(-1)
    M = np.zeros((real.size, real.size))
    for i, block in enumerate(dense_metric(struct, u, data.f_max_list)):
        M[U_DIM * i : U_DIM * (i + 1), U_DIM * i : U_DIM * (i + 1)] = block
    M, G = M[np.ix_(real, real)], data.G_u[:, real]
    r = G.shape[0]
    kkt = np.block([[M, G.T], [G, np.zeros((r, r))]])
    expected = np.linalg.solve(kkt, np.concatenate((-g[real], np.zeros(r))))[: real.sum()]
    np.testing.assert_allclose(d.reshape(-1)[real], expected, rtol=1e-8, atol=1e-12)
    assert np.all(d.reshape(-1)[~real] == 0.0)
    assert norm2 == pytest.approx(float(expected @ M @ expected), rel=1e-8)
    assert dual2 == pytest.approx(float(g[real] @ np.linalg.solve(M, g[real])), rel=1e-8)


def test_block_and_direct_projections_need_the_frobenius_metric():
    grasp = mixed_grasp()
    with pytest.raises(ValueError, match="projection"):
        solve(grasp, [0, 0, 9.81, 0, 0, 0], "bhm", projection="block")
    with pytest.raises(ValueError, match="metric"):
        solve(grasp, [0, 0, 9.81, 0, 0, 0], "bhm", metric="riemann")


@pytest.mark.parametrize("metric", ["barrier", "frobenius"])
def test_both_metrics_reach_newtons_optimum(metric):
    grasp = mixed_grasp()
    wrench = [0.5, -0.3, 9.81, 0.01, 0.02, -0.01]
    sol = solve(grasp, wrench, "bhm", metric=metric)
    newton = solve(grasp, wrench, "bhm-newton", tol=1e-14, history=True)  # the Python loop
    assert sol.status == newton.status == "optimal", sol.message
    assert sol.fun == pytest.approx(newton.fun, rel=1e-12)
    assert np.abs(sol.x - newton.x).max() <= 1e-7 * np.abs(newton.x).max()
    assert sol.info["metric"] == metric
