"""Bad input raises ValueError naming the field; infeasible and failing solves say so."""

import numpy as np
import pytest

from grasp_forces import BackendResult, Contact, Grasp, register_method, registry, solve

OK = {"position": [0, -0.05, 0], "normal": [0, 1, 0]}


def pair(**kwargs):
    return Grasp([Contact(**{**OK, **kwargs}), Contact([0, 0.05, 0], [0, -1, 0])])


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"position": [0, 0]}, "position"),
        ({"position": [0, np.nan, 0]}, "position"),
        ({"normal": [0, np.inf, 0]}, "normal"),
        ({"normal": [0, 0, 0]}, "normal"),
        ({"normal": "up"}, "normal"),
        ({"mu": 0}, "mu"),
        ({"mu": -0.5}, "mu"),
        ({"mu": np.nan}, "mu"),
        ({"model": "sf"}, "torsional_mu"),
        ({"model": "sf", "torsional_mu": -1}, "torsional_mu"),
        ({"model": "hard"}, "model"),
        ({"f_max": 0}, "f_max"),
        ({"tangent": [0, 2, 0]}, "tangent"),
    ],
)
def test_contact_rejects(kwargs, field):
    with pytest.raises(ValueError, match=f"^{field}"):
        Contact(**{**OK, **kwargs})


def test_grasp_rejects():
    with pytest.raises(ValueError, match="^contacts"):
        Grasp([])
    with pytest.raises(ValueError, match=r"^contacts\[1\]"):
        Grasp([Contact(**OK), "finger"])


W = [0, 0, 9.81, 0, 0, 0]


@pytest.mark.parametrize(
    "args, kwargs, field",
    [
        ((W[:5],), {}, "wrench"),
        (([0, 0, np.nan, 0, 0, 0],), {}, "wrench"),
        ((W, "magic"), {}, "method"),
        ((W, "socp", "min_effort"), {}, "objective"),
        ((W, "lp", "min_norm"), {}, "objective"),
        ((W, "socp"), {"tolerance": 1e-3}, "options"),
        ((W, "socp"), {"backend": "mosek-direct"}, "backend"),
        ((W, "socp"), {"backend": "cvxpy", "cvxpy_solver": "NOT_A_SOLVER"}, "cvxpy_solver"),
        ((W, "socp", "min_norm"), {"weights": np.ones(5)}, "weights"),
        ((W, "socp", "min_norm"), {"weights": -np.ones(6)}, "weights"),
        ((W, "socp", "min_normal"), {"weights": np.ones(6)}, "weights"),
        ((W, "qp"), {"warm_start": np.ones(4)}, "warm_start"),
        ((W, "qp"), {"solver": "gurobi"}, "solver"),
        ((W, "lp"), {"facets": 2}, "facets"),
        ((W, "lp"), {"facets": 8.5}, "facets"),
        ((W, "lp"), {"approximation": "middle"}, "approximation"),
        ((W, "qp"), {"tol": -1}, "tol"),
        ((W, "socp"), {"tol": -1}, "tol"),
        ((W, "socp"), {"tol": np.nan}, "tol"),
        ((W, "socp"), {"tol": 5}, "tol"),
        ((W, "socp"), {"tol": "tight"}, "tol"),
        ((W, "socp"), {"max_iter": "abc"}, "max_iter"),
        ((W, "socp"), {"max_iter": 0}, "max_iter"),
        ((W, "socp"), {"max_iter": 2.5}, "max_iter"),
        ((W, "socp"), {"max_iter": True}, "max_iter"),
        ((W, "socp"), {"verbose": "yes"}, "verbose"),
        ((W, "socp"), {"backend": "cvxpy", "tol": -1}, "tol"),
        ((W, "socp"), {"backend": "cvxpy", "cvxpy_solver": 3}, "cvxpy_solver"),
        ((W, "lp"), {"max_iter": -3}, "max_iter"),
        ((W, "lp"), {"max_iter": "abc"}, "max_iter"),
        ((W, "lp"), {"tol": 0}, "tol"),
        ((W, "qp"), {"max_iter": "abc"}, "max_iter"),
        ((W, "qp"), {"verbose": 1}, "verbose"),
        ((W, "qp"), {"solver_options": [1]}, "solver_options"),
        ((W, "qp"), {"solver": None}, "solver"),
    ],
)
def test_solve_rejects(args, kwargs, field):
    with pytest.raises(ValueError, match=f"^{field}") as info:
        solve(pair(), *args, **kwargs)
    if field == "objective":
        assert "supported" in str(info.value)
    if field in ("solver", "method"):
        assert "osqp" in str(info.value) or "socp" in str(info.value)


@pytest.mark.parametrize("method", ["lp", "qp"])
def test_max_iter_none_is_accepted_only_where_documented(method):
    if method == "lp":
        assert solve(pair(), W, "lp", max_iter=None).success
    else:
        with pytest.raises(ValueError, match="^max_iter"):
            solve(pair(), W, "qp", max_iter=None)


def test_solve_rejects_non_grasp():
    with pytest.raises(ValueError, match="^grasp"):
        solve([Contact(**OK)], W)


@pytest.mark.parametrize("method", ["socp", "lp", "qp"])
def test_one_sided_pull_is_infeasible(method):
    """All contacts on the −y side push +y: pulling towards −y is impossible."""
    grasp = Grasp(
        [Contact([0.02, -0.046, 0], [-0.4, 0.92, 0]), Contact([-0.02, -0.046, 0], [0.4, 0.92, 0])]
    )
    sol = solve(grasp, [0, -5, 0, 0, 0, 0], method)
    assert sol.status == "infeasible" and not sol.success and sol.message
    assert np.all(np.isnan(sol.x))


def test_wrench_outside_range_of_G_is_infeasible():
    """Two point contacts cannot apply a moment about the line joining them."""
    grasp = pair()
    sol = solve(grasp, [0, 0, 0, 0, 1.0, 0])
    assert sol.status == "infeasible" and "range of G" in sol.message


@pytest.mark.parametrize("eps", [1e-9, 1e-7, 9e-7, 5e-6])
def test_tiny_unreachable_part_is_projected_for_every_method(eps):
    """Rank-5 G (two point contacts), a moment about their axis below the tolerance: every
    method solves the projected wrench (the same optimum, mg/μ), the residual is reported
    against the wrench as given (= the unreachable part, by Pythagoras)."""
    grasp = pair(mu=0.5)
    wrench = np.array([0, 0, 9.81, 0, eps, 0])
    got = []

    @register_method("test-spy", models={"pcwf"}, objectives=("min_normal",))
    def spy(problem):
        got.append(np.array(problem.wrench))
        return BackendResult(np.zeros(grasp.m), "error", "spy")

    try:
        solve(grasp, wrench, "test-spy")
    finally:
        registry.unregister_method("test-spy")
    assert got[0] == pytest.approx(
        [0, 0, 9.81, 0, 0, 0], abs=1e-14
    )  # the backend's wrench is in range(G)
    assert grasp.unreachable(got[0]) <= 1e-15
    seen = {}
    for method in ("socp", "lp", "qp", "bhm"):
        sol = solve(grasp, wrench, method)
        assert sol.success, (method, sol.message)
        assert sol.residual == pytest.approx(eps, rel=1e-3, abs=1e-9)
        assert np.array_equal(sol.wrench, wrench)
        seen[method] = sol.normal_forces.sum()
    assert seen["socp"] == pytest.approx(9.81 / 0.5, rel=1e-6)
    assert seen["lp"] == pytest.approx(9.81 / 0.5, rel=1e-6)


@pytest.fixture
def scratch_method():
    names = []
    yield names
    for name in names:
        registry.unregister_method(name)


def test_backend_exception_is_reported(scratch_method):
    @register_method("test-crash", models={"pcwf"}, objectives=("min_normal",))
    def crash(problem):
        raise RuntimeError("factorisation exploded")

    scratch_method.append("test-crash")
    sol = solve(pair(), W, "test-crash")
    assert sol.status == "error" and "factorisation exploded" in sol.message


@pytest.mark.parametrize(
    "returned", [None, (np.zeros(6), "optimal"), {"x": np.zeros(6)}, "optimal"]
)
def test_backend_returning_something_else_is_an_error(scratch_method, returned):
    @register_method("test-wrong-type", models={"pcwf"}, objectives=("min_normal",))
    def wrong(problem):
        return returned

    scratch_method.append("test-wrong-type")
    sol = solve(pair(), W, "test-wrong-type")
    assert sol.status == "error" and not sol.success
    assert "not a BackendResult" in sol.message and np.all(np.isnan(sol.x))


def test_backend_with_unusable_fields_is_an_error(scratch_method):
    @register_method("test-bad-fields", models={"pcwf"}, objectives=("min_normal",))
    def bad(problem, *, what="iterations"):
        result = BackendResult(np.zeros(problem.grasp.m), "optimal")
        if what == "iterations":
            result.nit = "many"
        elif what == "shape":
            result.x = np.zeros(3)
        else:
            result.x = "nope"
        return result

    scratch_method.append("test-bad-fields")
    for what in ("iterations", "shape", "x"):
        sol = solve(pair(), W, "test-bad-fields", what=what)
        assert sol.status == "error" and "backend" in sol.message, what


def test_backend_fields_of_other_types_are_converted(scratch_method):
    """x as a list and nit as a numpy integer are converted, then checked like any x: the
    same answer as the backend they come from; info that is not a dict is an error."""
    from grasp_forces.solvers.socp import solve_socp

    @register_method("test-loose-types", models={"pcwf"}, objectives=("min_normal",))
    def loose(problem, *, what="x"):
        result = solve_socp(problem)
        if what == "x":
            result.x, result.nit = result.x.tolist(), np.int64(result.nit)
        else:
            result.info = [("backend", "clarabel")]
        return result

    scratch_method.append("test-loose-types")
    grasp = pair()
    reference = solve(grasp, W, "socp")
    sol = solve(grasp, W, "test-loose-types")
    assert sol.status == "optimal" and type(sol.nit) is int
    assert np.array_equal(sol.x, reference.x)
    sol = solve(grasp, W, "test-loose-types", what="info")
    assert sol.status == "error" and "info of type list" in sol.message


def test_backend_cannot_mutate_the_cached_grasp_map(scratch_method):
    """problem.G is the grasp's cached G: read-only, so an in-place write fails loudly (as an
    "error" solution) and the grasp keeps its map."""

    @register_method("test-mutator", models={"pcwf"}, objectives=("min_normal",))
    def mutator(problem, *, target="G"):
        array = {"G": problem.G, "wrench": problem.wrench}[target]
        array[-1] *= 20.0
        return BackendResult(np.zeros(problem.grasp.m), "optimal")

    scratch_method.append("test-mutator")
    grasp = pair()
    before = grasp.grasp_map()
    for target in ("G", "wrench"):
        sol = solve(grasp, W, "test-mutator", target=target)
        assert sol.status == "error" and "read-only" in sol.message
    assert np.array_equal(grasp.grasp_map(), before)
    assert solve(grasp, W).fun == pytest.approx(9.81 / 0.5, rel=1e-7)


def test_option_errors_raise_other_backend_errors_are_reported(scratch_method):
    """A backend's OptionError reaches the caller (a ValueError naming the option); any other
    exception it raises, a ValueError included, is an "error" solution saying what it was."""
    from grasp_forces import OptionError

    @register_method("test-raiser", models={"pcwf"}, objectives=("min_normal",))
    def raiser(problem, *, kind="option"):
        if kind == "option":
            raise OptionError("kind: not this one")
        raise ValueError("an internal failure")

    scratch_method.append("test-raiser")
    with pytest.raises(ValueError, match="^kind"):
        solve(pair(), W, "test-raiser")
    sol = solve(pair(), W, "test-raiser", kind="internal")
    assert sol.status == "error" and "ValueError: an internal failure" in sol.message


def test_a_lying_backend_is_rejected(scratch_method):
    """ "optimal" with x outside the cones or off G x = w is turned into an error."""

    @register_method("test-liar", models={"pcwf"}, objectives=("min_normal",))
    def liar(problem, *, mode="cone"):
        x = np.linalg.lstsq(problem.G, problem.wrench, rcond=None)[0]  # ignores the cones
        return BackendResult(x if mode == "cone" else np.zeros_like(x), "optimal")

    scratch_method.append("test-liar")
    sol = solve(pair(), W, "test-liar")
    assert sol.status == "error" and "cone violated" in sol.message and sol.cone_margin < 0
    sol = solve(pair(), W, "test-liar", mode="residual")
    assert sol.status == "error" and "residual" in sol.message
