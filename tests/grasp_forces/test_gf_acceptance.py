"""The acceptance check's cone distance against an independent projection, and inputs that
used to give silent wrong answers (tiny μ, huge normals, boundary cases, huge facet counts)."""

import cvxpy as cp
import numpy as np
import pytest
from scipy.optimize import brentq, linprog, minimize

from grasp_forces import Contact, Grasp, solve
from grasp_forces.pyramid import linprog_status

MU, MU_T = 0.6, 0.004
METHODS = (
    ("socp", "min_normal"),
    ("socp", "min_norm"),
    ("lp", "min_normal"),
    ("qp", "min_norm"),
    ("bhm", "bhm"),
    ("bhm-newton", "bhm"),
    ("sdp", "bhm"),
    ("sdp", "min_normal"),
)


def projection_distance(model: str, x: np.ndarray) -> float:
    """min ‖x − p‖ over p in the cone of docs/conventions.md, by Clarabel through cvxpy; for SF
    the spin moment counts in force units, m_n μ/μ_t."""
    if model == "fp":
        return max(0.0, -x[0])
    p = cp.Variable(len(x))
    if model == "pcwf":
        cone = [cp.SOC(MU * p[2], p[:2])]
        metric = np.ones(3)
    else:  # (f_t1² + f_t2²)/μ² + m_n²/μ_t² ≤ f_n²
        cone = [cp.SOC(p[2], cp.hstack([p[0] / MU, p[1] / MU, p[3] / MU_T]))]
        metric = np.array([1.0, 1.0, 1.0, MU / MU_T])
    problem = cp.Problem(cp.Minimize(cp.norm(cp.multiply(metric, x - p))), cone)
    problem.solve(solver="CLARABEL", tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
    assert problem.status == cp.OPTIMAL
    return float(problem.value)


def boundary_distance(model: str, x: np.ndarray) -> float:
    """Distance from x to the cone's boundary by brute force over its rays (f_n ↦ (μ σ u, σ),
    u a unit vector of the tangential space): the nearest point of each ray in closed form
    (σ* = max(0, (μ u·v + f_n)/(1 + μ²))), minimised over 20 000 seeded directions u and then
    refined by Nelder–Mead on u's angles. FP: the boundary is f_n = 0."""
    if model == "fp":
        return abs(x[0])
    v = x[:2] if model == "pcwf" else np.array([x[0], x[1], x[3] * MU / MU_T])
    f_n = x[2]

    def ray_distance(u):
        u = u / np.linalg.norm(u, axis=-1, keepdims=True)
        sigma = np.maximum(0.0, (MU * (u @ v) + f_n) / (1 + MU**2))
        return np.sqrt(np.sum((v - MU * sigma[..., None] * u) ** 2, axis=-1) + (f_n - sigma) ** 2)

    samples = np.random.default_rng(0).normal(size=(20_000, len(v)))
    best = samples[np.argmin(ray_distance(samples))]
    refined = minimize(
        lambda u: float(ray_distance(u[None, :])[0]),
        best,
        method="Nelder-Mead",
        options={"xatol": 1e-12, "fatol": 1e-15, "maxiter": 20_000},
    )
    return float(refined.fun)


def random_point(rng, model: str, ratio: float, f_n: float) -> np.ndarray:
    """A contact-frame point with ‖v‖ = ratio · μ |f_n| in the scaled coordinates of the cone
    (FP: f_n itself, 0 on the cone's boundary and negative outside)."""
    if model == "fp":
        return np.array([0.0 if ratio == 1.0 else f_n if ratio < 1.0 else -abs(f_n)])
    direction = rng.normal(size=2 if model == "pcwf" else 3)
    direction *= ratio * MU * abs(f_n) / np.linalg.norm(direction)
    if model == "pcwf":
        return np.array([direction[0], direction[1], f_n])
    return np.array([direction[0], direction[1], f_n, direction[2] * MU_T / MU])


@pytest.mark.parametrize("model", ["fp", "pcwf", "sf"])
def test_cone_margin_is_the_euclidean_distance_to_the_cone(model):
    grasp = Grasp(
        [
            Contact(
                [0, 0, 0],
                [0, 0, 1],
                mu=MU,
                model=model,
                torsional_mu=MU_T if model == "sf" else None,
            )
        ]
    )
    rng = np.random.default_rng(5)
    cases = []
    for _ in range(12):
        scale = 10.0 ** rng.uniform(-2, 3)
        cases += [
            ("inside", rng.uniform(0.0, 0.95), scale),
            ("on", 1.0, scale),
            ("outside", rng.uniform(1.2, 30.0), scale),
            ("outside", rng.uniform(0.0, 30.0), -scale),
        ]
    for where, ratio, f_n in cases:
        x = random_point(rng, model, ratio, f_n)
        margin, distance = grasp.cone_margin(x), projection_distance(model, x)
        size = 1.0 + np.abs(x).max() * (MU / MU_T if model == "sf" else 1.0)
        if where == "outside":
            assert margin == pytest.approx(-distance, rel=1e-6, abs=1e-9 * size), (x, where)
        elif where == "on":
            assert abs(margin) <= 1e-12 * size and distance <= 1e-8 * size, (x, margin, distance)
        else:
            assert margin > 0.0 and distance <= 1e-8 * size, (x, margin, distance)
            assert margin == pytest.approx(boundary_distance(model, x), rel=1e-7), (x, where)


TINY_MU = (1e-16, 1e-12, 1e-8, 1e-4)


def tiny_friction_grasp(mu: float) -> Grasp:
    """The lower finger (μ tiny) pushes up, the upper one (μ = 0.5) down, both on the z axis."""
    return Grasp([Contact([0, 0, 0], [0, 0, 1], mu=mu), Contact([0, 0, 0.05], [0, 0, -1], mu=0.5)])


@pytest.mark.parametrize("mu", TINY_MU)
@pytest.mark.parametrize(("method", "objective"), [m for m in METHODS if m[1] != "bhm"])
def test_tiny_friction_never_gives_pulling_forces(method, objective, mu):
    """A 1 N downward load: only the upper finger can push down, so f_n = (0, 1) is the
    unique optimum of Σ f_n and of ‖x‖² (any squeeze f_n = (s, 1 + s) adds force)."""
    sol = solve(tiny_friction_grasp(mu), [0, 0, -1, 0, 0, 0], method, objective)
    assert sol.status == "optimal", sol.message
    np.testing.assert_allclose(sol.normal_forces, [0.0, 1.0], atol=1e-6)
    assert sol.cone_margin >= -1e-6


def tiny_friction_phi_optimum(mu: float) -> float:
    """f_n of the lower finger at Φ's optimum: no tangential forces, so each PCWF block has the
    triple eigenvalue a = μ f_n and Φ = Σ 3a + 3/a; with f_n = (s, 1 + s),
    dΦ/ds = 3μ − 3/(μ s²) + 1.5 − 6/(1 + s)² = 0 (negative at s → 0, positive at s = 1e9)."""
    return brentq(
        lambda f: 3 * mu - 3 / (mu * f * f) + 1.5 - 6 / (1 + f) ** 2,
        1e-3 / mu**0.5,
        1e3 / mu**0.5,
        xtol=1e-300,
        rtol=4 * np.finfo(float).eps,
    )


@pytest.mark.parametrize("mu", TINY_MU)
def test_tiny_friction_phi_optimum_squeezes_by_the_closed_form(mu):
    """Φ's barrier on the nearly frictionless finger squeezes: f_n ≈ (√(2/μ), 1 + √(2/μ)) N."""
    expected = tiny_friction_phi_optimum(mu)
    sol = solve(tiny_friction_grasp(mu), [0, 0, -1, 0, 0, 0], "bhm-newton", tol=1e-14)
    assert sol.status == "optimal", sol.message
    np.testing.assert_allclose(sol.normal_forces, [expected, 1.0 + expected], rtol=1e-9)


@pytest.mark.parametrize("method", ["bhm", "sdp"])
def test_tiny_friction_phi_optimum_of_the_flow_and_the_sdp(method):
    """At μ = 1e-16 an "optimal" answer is the closed-form optimum, to 1e-6. Neither method can
    resolve a = μ f_n ≈ 1e-8 next to forces of 1e8 N (the tangential forces the wrench leaves
    to the lower finger are known to ε · 1e8 N): the flow's line search ends short of
    stationarity, the SDP's Φ(x) exceeds its dual bound, and both say "error"."""
    expected = tiny_friction_phi_optimum(1e-16)
    sol = solve(tiny_friction_grasp(1e-16), [0, 0, -1, 0, 0, 0], method)
    assert sol.status != "optimal" or abs(sol.normal_forces[0] / expected - 1) <= 1e-6, (
        sol.normal_forces
    )


def test_huge_normals_are_normalised():
    expected = Contact([0, 0, 0], [0, 0, 1]).normal
    np.testing.assert_array_equal(Contact([0, 0, 0], [0, 0, 1e200]).normal, expected)
    np.testing.assert_allclose(
        Contact([0, 0, 0], [1e300, -1e300, 0]).normal, [2**-0.5, -(2**-0.5), 0], rtol=1e-15
    )
    grasp = Grasp.from_arrays([[0, -0.05, 0], [0, 0.05, 0]], [[0, 1e200, 0], [0, -1e250, 0]])
    np.testing.assert_array_equal(grasp.contacts[0].normal, [0, 1, 0])
    np.testing.assert_array_equal(grasp.contacts[1].normal, [0, -1, 0])
    for method, objective in METHODS:
        sol = solve(grasp, [0, 0, 9.81, 0, 0, 0], method, objective)
        assert sol.success and sol.normal_forces.min() > 0.0, (method, objective, sol.message)
    assert solve(grasp, [0, 0, 9.81, 0, 0, 0]).fun == pytest.approx(9.81 / 0.5, rel=1e-7)


def test_facet_count_is_bounded():
    grasp = Grasp([Contact([0, -0.05, 0], [0, 1, 0]), Contact([0, 0.05, 0], [0, -1, 0])])
    for method in ("lp", "qp"):
        with pytest.raises(ValueError, match="facets"):
            solve(grasp, [0, 0, 1, 0, 0, 0], method, facets=100_000)


def test_a_highs_model_error_is_an_error_not_infeasible():
    model_error = linprog(
        [1, 1], A_eq=[[1, 1]], b_eq=[1e30], bounds=[(0, None)] * 2, method="highs"
    )
    assert model_error.status == 2  # scipy's code for infeasibility ...
    assert linprog_status(model_error) == "error"  # ... but HiGHS could not even take the model
    infeasible = linprog([1, 1], A_eq=[[1, 1]], b_eq=[-1], bounds=[(0, None)] * 2, method="highs")
    assert linprog_status(infeasible) == "infeasible"


def limited_antipodal(f_max: float) -> Grasp:
    return Grasp(
        [
            Contact([0, -0.05, 0], [0, 1, 0], mu=0.5, f_max=f_max),
            Contact([0, 0.05, 0], [0, -1, 0], mu=0.5, f_max=f_max),
        ]
    )


def limited_phi_optimum(f_max: float, load: float = 9.81, mu: float = 0.5) -> float:
    """f_n of Φ's optimum for limited_antipodal holding ``load`` along z: per contact
    3a + 1/a + 2a/(a² − t²) + 1/(f_max − f_n) (a = μ f_n, t = load/2; the slack block has
    W_p = 0, W_i = 1), whose derivative in f_n is bracketed by the cone and the limit."""
    t = load / 2
    low, gap = t / mu, f_max - t / mu  # in e = f_n − t/μ ∈ (0, gap), free of cancellation

    def slope(e):
        a = t + mu * e
        return (
            mu * (3 - 1 / a**2 - 2 * (a * a + t * t) / (mu * e * (2 * t + mu * e)) ** 2)
            + 1 / (gap - e) ** 2
        )

    e = brentq(slope, 1e-6 * gap, (1 - 1e-6) * gap, xtol=1e-300, rtol=4 * np.finfo(float).eps)
    return low + e


#: f_max = 9.81 (1 + δ) N against a need of 9.81 N per finger: δ, and the expected status per
#: barrier method. bhm-newton resolves margins down to 1e-8 of the load; the flow's line
#: search and Clarabel stop before it (an "error", never a wrong verdict); Clarabel's answer at
#: 1e-6 has a singular P (its slack within Clarabel's tolerance of 0), accepted since the LMI
#: test finds an interior; below the margin SOCP's accuracy no method claims either way, and a
#: limit 1e-4 short is certified infeasible.
NEAR_LIMIT = (
    (1e-2, {"bhm": "optimal", "bhm-newton": "optimal", "sdp": "optimal"}),
    (1e-4, {"bhm": "optimal", "bhm-newton": "optimal", "sdp": "optimal"}),
    (1e-6, {"bhm": "optimal", "bhm-newton": "optimal", "sdp": "optimal"}),
    (1e-8, {"bhm": "error", "bhm-newton": "optimal", "sdp": "error"}),
    (1e-11, {"bhm": "error", "bhm-newton": "error", "sdp": "error"}),
    (-1e-4, {"bhm": "infeasible", "bhm-newton": "infeasible", "sdp": "infeasible"}),
)


@pytest.mark.parametrize(("delta", "expected"), NEAR_LIMIT)
def test_barrier_methods_near_an_f_max_that_still_has_an_interior(delta, expected):
    f_max = 9.81 * (1 + delta)
    grasp = limited_antipodal(f_max)
    for method, status in expected.items():
        sol = solve(grasp, [0, 0, 9.81, 0, 0, 0], method)
        assert sol.status == status, (method, sol.message)
        if status == "optimal":
            fn = limited_phi_optimum(f_max)
            np.testing.assert_allclose(
                sol.normal_forces, fn, rtol=1e-6 if method == "sdp" else 1e-9, err_msg=method
            )
            # the barrier keeps f_n < f_max; Clarabel's x to its tolerance of the limit
            assert sol.normal_forces.max() < f_max * (1 + (1e-6 if method == "sdp" else 0.0))


def test_f_max_equal_to_the_load_has_no_strict_interior():
    """Each finger must give exactly f_max = m g/(2μ): the exact-cone methods find that point;
    the barrier methods need a strict interior, which no margin test can tell from one
    thinner than its accuracy: "error", saying so, not "infeasible" without a certificate."""
    grasp = limited_antipodal(9.81)
    for method, objective in METHODS:
        sol = solve(grasp, [0, 0, 9.81, 0, 0, 0], method, objective)
        if objective == "bhm":
            assert sol.status == "error" and "thin" in sol.message, (method, sol.message)
        else:  # the pyramids of lp and qp have an edge along the load (their first tangent is e_x)
            assert sol.success and sol.normal_forces == pytest.approx([9.81, 9.81], rel=1e-6), (
                method,
                sol.message,
            )


def soft_pair(tilt: float) -> Grasp:
    """Two soft fingers on a 5 cm ball, the second normal tilted by ``tilt`` towards +x: at the
    friction angle atan μ the squeeze along the line between them lies on that contact's cone
    boundary, and on an edge of its inscribed 8-edge pyramid (the first tangent is e_x)."""
    return Grasp(
        [
            Contact([0, -0.05, 0], [0, 1, 0], mu=0.5, model="sf", torsional_mu=0.005),
            Contact(
                [0, 0.05, 0],
                [np.sin(tilt), -np.cos(tilt), 0],
                mu=0.5,
                model="sf",
                torsional_mu=0.005,
            ),
        ]
    )


def test_ferrari_canny_is_exactly_zero_when_the_origin_is_on_the_hull():
    angle = np.arctan(0.5)
    for shortfall in (1e-15, 1e-13, 1e-11):  # the origin on the hull up to round-off
        grasp = soft_pair(angle * (1.0 - shortfall))
        assert not grasp.force_closure()
        assert grasp.ferrari_canny(tol=0.0) < 1e-11  # qhull's round-off, not a margin
        assert grasp.ferrari_canny() == 0.0
    inside = soft_pair(0.9 * angle)
    assert inside.force_closure() and inside.ferrari_canny() > 0.01


def test_time_limit_is_its_own_status():
    grasp = Grasp(
        [
            Contact([0, -0.05, 0], [0, 1, 0], mu=0.5, model="sf", torsional_mu=0.005),
            Contact([0, 0.05, 0], [0, -1, 0], mu=0.5, model="sf", torsional_mu=0.005),
        ]
    )
    for method in ("bhm", "bhm-newton"):
        sol = solve(grasp, [0, 0, 9.81, 0, 0, 0], method, time_limit=1e-9)
        assert sol.status == "time_limit" and not sol.success and "time limit" in sol.message
        assert solve(grasp, [0, 0, 9.81, 0, 0, 0], method, time_limit=60.0).success
        with pytest.raises(ValueError, match="time_limit"):
            solve(grasp, [0, 0, 9.81, 0, 0, 0], method, time_limit=-1.0)
