"""Bad input raises ValueError naming the field; infeasible and failing solves say so."""

import numpy as np
import pytest

from grasp_forces import BackendResult, Contact, Grasp, register_method, solve
from grasp_forces import registry

OK = dict(position=[0, -0.05, 0], normal=[0, 1, 0])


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
    ],
)
def test_solve_rejects(args, kwargs, field):
    with pytest.raises(ValueError, match=f"^{field}") as info:
        solve(pair(), *args, **kwargs)
    if field == "objective":
        assert "supported" in str(info.value)
    if field in ("solver", "method"):
        assert "osqp" in str(info.value) or "socp" in str(info.value)


def test_solve_rejects_non_grasp():
    with pytest.raises(ValueError, match="^grasp"):
        solve([Contact(**OK)], W)


@pytest.mark.parametrize("method", ["socp", "lp", "qp"])
def test_one_sided_pull_is_infeasible(method):
    """All contacts on the −y side push +y: pulling towards −y is impossible."""
    grasp = Grasp([Contact([0.02, -0.046, 0], [-0.4, 0.92, 0]), Contact([-0.02, -0.046, 0], [0.4, 0.92, 0])])
    sol = solve(grasp, [0, -5, 0, 0, 0, 0], method)
    assert sol.status == "infeasible" and not sol.success and sol.message
    assert np.all(np.isnan(sol.x))


def test_wrench_outside_range_of_G_is_infeasible():
    """Two point contacts cannot apply a moment about the line joining them."""
    grasp = pair()
    sol = solve(grasp, [0, 0, 0, 0, 1.0, 0])
    assert sol.status == "infeasible" and "range of G" in sol.message


@pytest.fixture
def scratch_method():
    names = []
    yield names
    for name in names:
        registry._REGISTRY.pop(name, None)


def test_backend_exception_is_reported(scratch_method):
    @register_method("test-crash", models={"pcwf"}, objectives=("min_normal",))
    def crash(problem):
        raise RuntimeError("factorisation exploded")

    scratch_method.append("test-crash")
    sol = solve(pair(), W, "test-crash")
    assert sol.status == "error" and "factorisation exploded" in sol.message


def test_a_lying_backend_is_rejected(scratch_method):
    """"optimal" with x outside the cones or off G x = w is turned into an error."""

    @register_method("test-liar", models={"pcwf"}, objectives=("min_normal",))
    def liar(problem, *, mode="cone"):
        x = np.linalg.lstsq(problem.G, problem.wrench, rcond=None)[0]  # ignores the cones
        return BackendResult(x if mode == "cone" else np.zeros_like(x), "optimal")

    scratch_method.append("test-liar")
    sol = solve(pair(), W, "test-liar")
    assert sol.status == "error" and "cone violated" in sol.message and sol.cone_margin < 0
    sol = solve(pair(), W, "test-liar", mode="residual")
    assert sol.status == "error" and "residual" in sol.message
