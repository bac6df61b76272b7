"""The BHM Grasping Force Generator (paper Section 3): bhm, bhm-newton, and sdp as the reference.

References are independent of the code under test: eigenvalues of the dense blocks,
I − A⁺A, finite differences of Φ evaluated as a dense trace, the SDP of the same Φ
(Clarabel), the SOCP's min Σ f_n, and an independent Nelder–Mead minimisation of Φ for the
paper's case (docs/bhm.md, "Checks and corrections").
"""

from __future__ import annotations

import numpy as np
import pytest

from grasp_forces import Contact, Grasp, solve
from grasp_forces.bhm.flow import NONMONOTONE_MEMORY
from grasp_forces.bhm.grasp_data import grasp_data
from grasp_forces.bhm.objective import IsotropicObjective, MatrixObjective, Weights, interior
from grasp_forces.bhm.projection import block_projection, direct_projection, reduced_projection
from grasp_forces.bhm.structure import block_basis, structure

RHO = 0.05
GRAVITY = np.array([0.0, 0.0, 9.81, 0.0, 0.0, 0.0])


def paper_grasp(**extra) -> Grasp:
    """Two soft fingers at ±y on a 50 mm ball (the paper's case; μ = 0.5, μ_t = 5 mm)."""
    return Grasp(
        [
            Contact([0, -RHO, 0], [0, 1, 0], mu=0.5, model="sf", torsional_mu=0.005, **extra),
            Contact([0, RHO, 0], [0, -1, 0], mu=0.5, model="sf", torsional_mu=0.005, **extra),
        ]
    )


def mixed_grasp() -> Grasp:
    """FP, PCWF and SF contacts with two f_max limits: every block kind at once."""
    return Grasp(
        [
            Contact([0, -RHO, 0], [0, 1, 0], mu=0.6, model="pcwf", f_max=40.0),
            Contact([0, RHO, 0], [0, -1, 0], mu=0.7, model="sf", torsional_mu=0.004, f_max=50.0),
            Contact([RHO, 0, 0.01], [-1, 0, -0.2], model="fp"),
            Contact([-RHO, 0.01, 0], [1, 0, 0], mu=0.4, model="pcwf"),
        ]
    )


def random_grasp(rng: np.random.Generator) -> Grasp:
    """A force-closure grasp of 2–8 contacts on a ball, FP/PCWF/SF mixed (SF only for 2)."""
    k = int(rng.integers(2, 9))
    while True:
        rho = rng.uniform(0.03, 0.08)
        contacts = []
        for _ in range(k):
            n = rng.normal(size=3)
            n /= np.linalg.norm(n)
            model = "sf" if k == 2 else str(rng.choice(["fp", "pcwf", "sf"], p=[0.2, 0.4, 0.4]))
            mu_t = rng.uniform(0.002, 0.01) if model == "sf" else None
            contacts.append(
                Contact(rho * n, -n, mu=rng.uniform(0.3, 1.0), model=model, torsional_mu=mu_t)
            )
        grasp = Grasp(contacts)
        if grasp.force_closure():
            return grasp


def random_wrench(rng: np.random.Generator, grasp: Grasp) -> np.ndarray:
    scale = max(float(np.linalg.norm(c.position)) for c in grasp.contacts)
    return np.concatenate((5.0 * rng.normal(size=3), 5.0 * scale * rng.normal(size=3)))


def dense_phi(grasp: Grasp, x: np.ndarray, W_p: np.ndarray, W_i: np.ndarray) -> float:
    """tr(W_p P + W_i P⁻¹) (eq. 17) on P assembled densely from the blocks."""
    blocks = [
        np.tensordot(x[s], block_basis(c), axes=1) for s, c in zip(grasp.slices(), grasp.contacts)
    ]
    blocks += [
        np.array([[c.f_max - x[s][c.contact_model.normal_index]]])
        for s, c in zip(grasp.slices(), grasp.contacts)
        if c.f_max
    ]
    n = sum(len(B) for B in blocks)
    P = np.zeros((n, n))
    o = 0
    for B in blocks:
        P[o : o + len(B), o : o + len(B)] = B
        o += len(B)
    return float(np.trace(W_p @ P + W_i @ np.linalg.inv(P)))


def relative(a, b) -> float:
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / max(np.linalg.norm(b), 1e-300))


# --- the blocks and the constraint set (eqs. 13–16) ---------------------------------
@pytest.mark.parametrize("model", ["fp", "pcwf", "sf"])
def test_block_positive_definite_exactly_inside_the_cone(model):
    rng = np.random.default_rng(3)
    contact = Contact(
        [0, 0, 0], [0, 0, 1], mu=0.6, model=model, torsional_mu=0.01 if model == "sf" else None
    )
    grasp = Grasp([contact])
    for _ in range(2000):
        x = rng.normal(size=contact.dim) * np.array([1.0, 1.0, 1.0, 0.02][: contact.dim])
        if model != "fp":
            x[2] = abs(x[2]) * 1.2
        eig = np.linalg.eigvalsh(np.tensordot(x, block_basis(contact), axes=1)).min()
        margin = grasp.cone_margin(x)
        if abs(margin) > 1e-9:
            assert (eig > 0) == (margin > 0)


def test_paper_case_dimensions_and_projector():
    grasp = paper_grasp()
    struct = structure(grasp.contacts)
    assert (struct.n, struct.l) == (8, 64)
    A1 = struct.A1.toarray()
    assert A1.shape == (56, 64) and np.linalg.matrix_rank(A1) == 56
    A = np.vstack((A1, grasp.grasp_map() @ struct.X))
    Q = direct_projection(struct, grasp.grasp_map())
    assert Q.shape == (64, 64)
    np.testing.assert_allclose(Q @ Q, Q, atol=1e-12)
    np.testing.assert_allclose(A @ Q, 0.0, atol=1e-12)
    np.testing.assert_allclose(Q, np.eye(64) - np.linalg.pinv(A) @ A, atol=1e-12)
    np.testing.assert_allclose(
        np.linalg.cond((struct.A1 @ struct.A1.T).toarray()), 3 + 2 * np.sqrt(2), rtol=1e-12
    )


@pytest.mark.parametrize("make", [paper_grasp, mixed_grasp])
def test_three_projections_are_the_same_projector(make):
    grasp = make()
    data = grasp_data(grasp)
    struct = data.struct
    A = np.vstack((struct.A1.toarray(), data.G_x @ struct.X))
    reference = np.eye(struct.l) - np.linalg.pinv(A) @ A
    L_u = struct.u_columns(struct.L)
    for Q in (
        direct_projection(struct, data.G_x),
        block_projection(struct, data.G_x),
        L_u @ reduced_projection(struct, data.G_u) @ L_u.T,
    ):
        np.testing.assert_allclose(Q, reference, atol=1e-12)
        np.testing.assert_allclose(A @ Q, 0.0, atol=1e-12)


def test_affine_map_and_constraint_rows():
    grasp = mixed_grasp()
    struct = structure(grasp.contacts)
    f_max = np.array([40.0, 50.0])
    x = np.random.default_rng(0).normal(size=grasp.m)
    P = struct.P_of_x(x, f_max)
    np.testing.assert_allclose(P, P.T)
    np.testing.assert_allclose(struct.A1 @ P.reshape(-1, order="F"), struct.q1(f_max), atol=1e-13)
    np.testing.assert_allclose(struct.x_of_P(P), x, atol=1e-13)
    assert np.linalg.matrix_rank(struct.A1.toarray()) == struct.l - struct.m
    np.testing.assert_allclose(P[-2:, -2:], np.diag(f_max - x[[2, 5]]))


# --- Φ and its derivatives ----------------------------------------------------------
@pytest.mark.parametrize("weights", ["identity", "scalar", "general"])
def test_gradient_and_hessian_match_finite_differences(weights):
    grasp = mixed_grasp()
    struct = structure(grasp.contacts)
    n = struct.n
    rng = np.random.default_rng(5)
    W = {"identity": (None, None), "scalar": (2.0, 0.5)}.get(weights)
    if W is None:
        A, B = rng.normal(size=(2, n, n))
        W = (A @ A.T + np.eye(n), B @ B.T + np.eye(n))
    w = Weights(struct, *W)
    f_max = np.array([40.0, 50.0])
    classes = [MatrixObjective] + ([IsotropicObjective] if w.isotropic else [])
    x = np.array([0.3, -0.2, 6.0, 0.1, 0.4, 7.0, 0.002, 5.0, 0.5, 0.1, 4.0])
    u = struct.u_from_x(x)
    for cls in classes:
        obj = cls(struct, w, f_max)
        state = interior(struct, u, f_max.tolist())
        assert obj.value_at(u, state) == pytest.approx(dense_phi(grasp, x, w.W_p, w.W_i), rel=1e-12)
        g, H = obj.derivatives(u, state)
        g = np.reshape(g, (-1, 4))
        H = np.reshape(H, (-1, 4, 4))
        eps = 1e-6
        for i, j in zip(*np.nonzero(struct.real)):
            step = np.zeros_like(u)
            step[i, j] = eps
            plus, minus = u + step, u - step
            fd = (obj.value(plus) - obj.value(minus)) / (2 * eps)
            assert g[i, j] == pytest.approx(fd, rel=1e-6, abs=1e-7)
            g_plus = np.reshape(
                obj.derivatives(plus, interior(struct, plus, f_max.tolist()), False)[0], (-1, 4)
            )
            g_minus = np.reshape(
                obj.derivatives(minus, interior(struct, minus, f_max.tolist()), False)[0], (-1, 4)
            )
            np.testing.assert_allclose(
                H[i, :, j][struct.real[i]],
                ((g_plus - g_minus)[i] / (2 * eps))[struct.real[i]],
                rtol=1e-5,
                atol=1e-6,
            )
        trial = u * 1.001
        change = obj.change(u, state, trial, interior(struct, trial, f_max.tolist()))
        assert change == pytest.approx(obj.value(trial) - obj.value(u), rel=1e-8)


# --- the paper's case ---------------------------------------------------------------
@pytest.mark.parametrize("method", ["bhm", "bhm-newton"])
def test_paper_case_optimum(method):
    """x_i = (4.905, 0, 11.227, 0) N, Φ = 50.934 (Nelder–Mead on Φ); tangential = m g / 2."""
    sol = solve(paper_grasp(), GRAVITY, method)
    assert sol.success
    assert sol.fun == pytest.approx(50.934, abs=5e-4)
    np.testing.assert_allclose(np.abs(sol.x[[1, 5]]), 9.81 / 2, rtol=1e-9)
    np.testing.assert_allclose(sol.normal_forces, 11.227, atol=5e-4)
    assert sol.fun == pytest.approx(dense_phi(sol.grasp, sol.x, np.eye(8), np.eye(8)), rel=1e-12)


@pytest.mark.parametrize(
    "make, wrench",
    [(paper_grasp, GRAVITY), (mixed_grasp, np.array([1.0, 2.0, 9.81, 0.05, -0.1, 0.02]))],
)
@pytest.mark.parametrize("step", ["bb", "doubling"])
def test_three_projections_give_identical_iterates(make, wrench, step):
    """The same iterates to 1e-10 over the first 30 iterations (the paper's case converges within them).

    Later, once α‖D‖² nears the round-off of Φ, a line-search decision can flip
    between projections whose Q differ by 1e-14; the iterates then re-converge.
    """
    grasp = make()
    runs = [
        solve(
            grasp,
            wrench,
            "bhm",
            metric="frobenius",
            projection=p,
            history=True,
            step=step,
            max_iter=30,
        )
        for p in ("direct", "block", "reduced")
    ]
    reference = runs[0].info["history"]
    for sol in runs:
        history = sol.info["history"]
        assert sol.nit == runs[0].nit
        np.testing.assert_allclose(history["x"], reference["x"], atol=1e-10)
        np.testing.assert_allclose(history["objective"], reference["objective"], rtol=1e-10)
    # Doubling: monotone descent; BB: each Φ below the largest of the previous NONMONOTONE_MEMORY.
    memory = NONMONOTONE_MEMORY if step == "bb" else 1
    phi = reference["objective"]
    for j in range(1, len(phi)):
        assert phi[j] <= max(phi[max(0, j - memory) : j]) + 1e-13 * phi[0]


# --- random force-closure grasps ----------------------------------------------------
@pytest.fixture(scope="module")
def random_cases():
    rng = np.random.default_rng(2024)
    cases = []
    for _ in range(100):
        grasp = random_grasp(rng)
        cases.append((grasp, random_wrench(rng, grasp)))
    return cases


def test_random_grasps_bhm_newton_and_sdp_agree(random_cases):
    """All 100 grasps: the flow, Newton and the SDP of the same Φ (Clarabel) agree; Newton ≤ 30
    cold iterations (≤ 15 from the squeeze or the balanced start, up to 25 on these grasps from
    the squeeze along an internal force found by alternating projections, docs/bhm.md
    "Feasible start")."""
    for grasp, wrench in random_cases:
        reference = solve(grasp, wrench, "sdp", objective="bhm")
        assert reference.success, reference
        for method in ("bhm", "bhm-newton"):
            sol = solve(grasp, wrench, method)
            assert sol.success, sol
            assert sol.fun == pytest.approx(reference.fun, rel=1e-6)
            assert relative(sol.x, reference.x) <= 1e-4
            n = structure(grasp.contacts).n
            assert sol.fun == pytest.approx(
                dense_phi(grasp, sol.x, np.eye(n), np.eye(n)), rel=1e-12
            )
            if method == "bhm-newton":
                assert sol.nit <= 30


def test_warm_start_after_a_small_wrench_change_takes_at_most_three_iterations(random_cases):
    rng = np.random.default_rng(7)
    for grasp, wrench in random_cases[:40]:
        previous = solve(grasp, wrench, "bhm-newton")
        changed = wrench * (1.0 + 1e-3 * rng.normal(size=6))
        sol = solve(grasp, changed, "bhm-newton", warm_start=previous)
        assert sol.success and sol.info["start"] == "warm"
        assert sol.nit <= 3
        cold = solve(grasp, changed, "bhm-newton")
        assert relative(sol.x, cold.x) <= 1e-5
        assert sol.fun == pytest.approx(cold.fun, rel=1e-10)


def test_small_inverse_weight_approaches_the_minimum_normal_force():
    """W_i → 0 and tr(W_p P) = Σ f_n (W_p = I/(n_b μ) per block): Φ → min Σ f_n of the SOCP."""
    grasp = Grasp(
        [
            Contact(
                [RHO * np.cos(t), RHO * np.sin(t), 0],
                [-np.cos(t), -np.sin(t), 0],
                mu=0.5,
                model="pcwf",
            )
            for t in 2 * np.pi * np.arange(3) / 3
        ]
    )
    wrench = np.array([1.0, -0.5, 9.81, 0.02, 0.01, 0.0])
    socp = solve(grasp, wrench, "socp", objective="min_normal").fun
    W_p = np.eye(9) / (3 * 0.5)
    gaps = []
    for w_i in (1e-2, 1e-4, 1e-6):
        sol = solve(grasp, wrench, "bhm-newton", W_p=W_p, W_i=w_i)
        assert sol.success
        gaps.append(sol.normal_forces.sum() - socp)
    assert 0 < gaps[2] < gaps[1] < gaps[0]
    assert gaps[2] <= 1e-2 * socp
    flow = solve(grasp, wrench, "bhm", W_p=W_p, W_i=1e-2)
    newton = solve(grasp, wrench, "bhm-newton", W_p=W_p, W_i=1e-2)
    assert flow.fun == pytest.approx(newton.fun, rel=1e-8)


def test_rank_five_grasp_two_point_contacts():
    """Two PCWF contacts: rank G = 5 (docs/bhm.md, "The projection"); the dependent row is dropped, not a crash."""
    grasp = Grasp(
        [Contact([0, -RHO, 0], [0, 1, 0], mu=0.5), Contact([0, RHO, 0], [0, -1, 0], mu=0.5)]
    )
    assert grasp_data(grasp).rank == 5
    reference = solve(grasp, GRAVITY, "sdp")
    for method in ("bhm", "bhm-newton"):
        sol = solve(grasp, GRAVITY, method)
        assert sol.success
        assert sol.fun == pytest.approx(reference.fun, rel=1e-6)
    torque_about_axis = np.array([0, 0, 0, 0, 0.1, 0])
    for method in ("bhm", "bhm-newton", "sdp"):
        assert solve(grasp, torque_about_axis, method).status == "infeasible"


def test_normal_force_limits_as_one_by_one_blocks():
    free = solve(paper_grasp(), GRAVITY, "bhm-newton")
    limited_grasp = paper_grasp(f_max=11.5)
    reference = solve(limited_grasp, GRAVITY, "sdp")
    for method in ("bhm", "bhm-newton"):
        sol = solve(limited_grasp, GRAVITY, method)
        assert sol.success and np.all(sol.normal_forces < 11.5)
        assert sol.fun == pytest.approx(reference.fun, rel=1e-6)
        assert relative(sol.x, reference.x) <= 1e-4
        # The default weights: W_p = I on the contact blocks, 0 on the f_max blocks; W_i = I.
        W_p = np.diag([1.0] * 8 + [0.0, 0.0])
        assert sol.fun == pytest.approx(dense_phi(limited_grasp, sol.x, W_p, np.eye(10)), rel=1e-12)
    assert not np.allclose(
        free.normal_forces, solve(limited_grasp, GRAVITY, "bhm-newton").normal_forces
    )


def test_default_slack_weights_are_a_barrier_only():
    """W_p = 0 on the f_max blocks under None and a scalar; W_i = 1 there (the barrier 1/s)."""
    struct = structure(paper_grasp(f_max=30.0).contacts)
    for W_p, p in ((None, 1.0), (2.0, 2.0)):
        w = Weights(struct, W_p, 0.5)
        assert w.isotropic and np.all(w.slack_p == 0.0) and np.all(w.slack_i == 0.5)
        assert all(np.array_equal(B, p * np.eye(4)) for B in w.p_blocks[:2])
    # A matrix is taken as given: PSD with positive-definite contact blocks, so the old default is reachable.
    assert np.all(Weights(struct, np.eye(10)).slack_p == 1.0)
    with pytest.raises(ValueError, match="W_p"):
        Weights(struct, np.diag([1.0] * 7 + [0.0] * 3))  # a contact block only semidefinite


LIMITS_AND_SHIFTS = [(30.0, 2e-3), (100.0, 1e-4), (1000.0, 1e-6)]


@pytest.mark.parametrize("f_max, shift", LIMITS_AND_SHIFTS)
def test_inactive_limit_barely_moves_the_optimum(f_max, shift):
    """An inactive f_max no longer rewards force: f_n moves by less than ``shift`` N (docs/bhm.md).

    The reference is independent of the slack weights' code path: sdp (Clarabel) for Φ and x,
    and Φ_free + Σ 1/(f_max − f_n) to second order in the (small) shift.
    """
    free = solve(paper_grasp(), GRAVITY, "bhm-newton")
    grasp = paper_grasp(f_max=f_max)
    reference = solve(grasp, GRAVITY, "sdp")
    newton = solve(grasp, GRAVITY, "bhm-newton")
    assert reference.success and newton.success
    for method in ("bhm", "bhm-newton"):
        sol = solve(grasp, GRAVITY, method)
        assert sol.success, sol.message
        assert sol.fun == pytest.approx(reference.fun, rel=1e-6)
        assert relative(sol.x, reference.x) <= 1e-4
        assert relative(sol.x, newton.x) <= 1e-7
    moved = newton.normal_forces - free.normal_forces
    assert np.all(moved < 0.0) and np.all(
        np.abs(moved) < shift
    )  # the barrier pushes f_n down, a little
    barrier = float(np.sum(1.0 / (f_max - newton.normal_forces)))
    assert newton.fun == pytest.approx(free.fun + barrier, rel=1e-5)


def test_old_slack_weight_rewarded_force():
    """W_p = 1 on the slack block rewards force: f_n = 11.816 N at f_max = 30 N (11.227 N without)."""
    sol = solve(paper_grasp(f_max=30.0), GRAVITY, "bhm-newton", W_p=np.eye(10))
    assert sol.normal_forces == pytest.approx([11.816, 11.816], abs=1e-3)
    assert sol.fun == pytest.approx(88.10, abs=1e-2)


def infeasible_cases():
    pull = Grasp([Contact([0, 0, 0], [0, 0, 1], mu=0.5)])
    three_fp = Grasp(
        [
            Contact([RHO * np.cos(t), RHO * np.sin(t), 0], [-np.cos(t), -np.sin(t), 0], model="fp")
            for t in (0.0, 2.0, 4.0)
        ]
    )
    return [
        ("pulling on one contact", pull, np.array([0, 0, -1.0, 0, 0, 0])),
        ("frictionless, tangential load", three_fp, np.array([0, 0, 1.0, 0, 0, 0])),
        ("f_max too low", paper_grasp(f_max=9.0), GRAVITY),
    ]


@pytest.mark.parametrize("name, grasp, wrench", infeasible_cases())
@pytest.mark.parametrize(
    "method, objective",
    [("bhm", None), ("bhm-newton", None), ("sdp", "bhm"), ("sdp", "min_normal")],
)
def test_infeasible_from_every_method(name, grasp, wrench, method, objective):
    sol = solve(grasp, wrench, method, objective)
    assert sol.status == "infeasible", (name, sol)
    assert np.all(np.isnan(sol.x))


def test_infeasible_reason_names_force_closure():
    grasp = Grasp([Contact([0, 0, 0], [0, 0, 1], mu=0.5)])
    sol = solve(grasp, [0, 0, -1.0, 0, 0, 0], "bhm-newton")
    assert "not force closure" in sol.message


def test_history_records_every_iteration():
    sol = solve(paper_grasp(), GRAVITY, "bhm-newton", history=True)
    history = sol.info["history"]
    assert len(history["objective"]) == sol.nit + 1
    assert history["x"].shape == (sol.nit + 1, 8)
    assert history["objective"][-1] == pytest.approx(sol.fun)


@pytest.mark.parametrize(
    "method, options, name",
    [
        ("bhm", {"projection": "fast"}, "projection"),
        ("bhm", {"step": "big"}, "step"),
        ("bhm", {"tol": -1.0}, "tol"),
        ("bhm", {"tol": 5.0}, "tol"),  # a tolerance must be < 1, as for every other method
        ("bhm-newton", {"tol": 1.0}, "tol"),
        ("bhm-newton", {"max_iter": 0}, "max_iter"),
        ("bhm-newton", {"history": "yes"}, "history"),
        ("bhm-newton", {"W_p": np.eye(3)}, "W_p"),
        ("bhm-newton", {"W_i": -np.eye(8)}, "W_i"),
        ("bhm", {"W_i": np.triu(np.ones((8, 8)))}, "W_i"),
        ("sdp", {"solver": "mosek"}, "solver"),
    ],
)
def test_bad_options_name_the_option(method, options, name):
    with pytest.raises(ValueError, match=name):
        solve(paper_grasp(), GRAVITY, method, **options)


def _central_fp_grasp() -> Grasp:
    """Four point contacts whose normals all pass through the centre: G has rank 3 (no torque)."""
    directions = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]) / np.sqrt(3)
    return Grasp.from_arrays(RHO * directions, -directions, mu=0.5, model="fp")


@pytest.mark.parametrize(
    ("moment", "expected"),
    [(2.3e-3, "infeasible"), (1e-9, "optimal"), (0.0, "optimal")],
)
def test_range_test_is_scale_free_for_every_method(moment, expected):
    """A rank-3 grasp and a wrench whose moment (outside range(G)) is ``moment`` × its force:
    every method gives the same verdict at every load from 1 µN to 1 GN, the range test
    being relative to the load (round-off-sized moments are projected away, larger ones
    make the wrench unreachable)."""
    from grasp_forces import available_methods

    grasp = _central_fp_grasp()
    assert grasp.rank == 3
    unit = np.array([0.3, -0.2, 0.9, 0.0, 0.0, 0.0])
    unit[3:] = moment * np.linalg.norm(unit[:3]) * np.array([0.6, 0.0, 0.8])
    methods = [name for name, info in available_methods().items() if "fp" in info.models]
    assert {"socp", "bhm", "bhm-newton", "sdp"} <= set(methods)
    for load in (1e-6, 1e-3, 1.0, 1e3, 1e6, 1e9):
        for method in methods:
            sol = solve(grasp, load * unit, method)
            assert sol.status == expected, (load, method, sol.message)
