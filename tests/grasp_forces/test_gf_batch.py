"""grasp_forces.batch against the per-grasp API on the same random grasps.

The references are independent solvers of the same problems: Clarabel's SOCP for the
force-closure margin and the min-Σf_n optimum, the Python Newton of ``bhm-newton`` for
the (unique) BHM forces and LAPACK's SVD for σ_min. The grasps include non-force-closure
ones, collinear contacts, two point contacts with friction (never force closure), soft
fingers and normal-force limits.
"""

import numpy as np
import pytest

from grasp_forces import Grasp, solve
from grasp_forces.batch import evaluate
from grasp_forces.problem import CHECK_TOL

WRENCH = np.array([0.3, -0.2, 9.81, 0.01, -0.02, 0.005])


def _ball(rng, n, k):
    d = rng.normal(size=(n, k, 3))
    d /= np.linalg.norm(d, axis=2, keepdims=True)
    return 0.05 * d, -d


def _collinear(rng, n, k):
    """Contacts on the x axis with random normals: rank G < 6."""
    positions = np.zeros((n, k, 3))
    positions[:, :, 0] = rng.uniform(-0.05, 0.05, size=(n, k))
    normals = rng.normal(size=(n, k, 3))
    return positions, normals


def _compare(positions, normals, wrench=WRENCH, **kwargs):
    result = evaluate(positions, normals, wrench=wrench, **kwargs)
    assert result.bhm_x is not None and result.bhm_status is not None
    assert result.min_normal_x is not None and result.min_normal_status is not None
    assert result.min_normal_objective is not None
    per_contact = {
        key: np.broadcast_to(np.asarray(v, dtype=float), positions.shape[:2])
        for key, v in kwargs.items()
        if key in ("mu", "torsional_mu", "f_max") and v is not None
    }
    counts = {"closure": 0, "bhm": 0, "min_normal": 0}
    for n in range(len(positions)):
        args = {key: [None if np.isinf(x) else x for x in v[n]] for key, v in per_contact.items()}
        grasp = Grasp.from_arrays(
            positions[n], normals[n], model=kwargs.get("model", "pcwf"), **args
        )
        closure = grasp.force_closure()
        assert result.closure[n] == closure, n
        counts["closure"] += closure
        assert result.rank[n] == grasp.rank
        assert result.sigma_min[n] == pytest.approx(grasp.sigma_min(), rel=1e-10, abs=1e-12)
        if grasp.rank == 6:
            margin = grasp.internal_force_margin()
            assert result.margin[n] == pytest.approx(margin, rel=1e-6, abs=1e-8), n
        bhm = solve(grasp, wrench, "bhm-newton")
        assert result.bhm_status[n] == bhm.status, n
        if bhm.success:
            counts["bhm"] += 1
            assert np.linalg.norm(result.bhm_x[n] - bhm.x) <= 1e-6 * np.linalg.norm(bhm.x), n
        socp = solve(grasp, wrench, "socp", "min_normal")
        assert result.min_normal_status[n] == socp.status, n
        if socp.success:
            counts["min_normal"] += 1
            assert result.min_normal_objective[n] == pytest.approx(socp.fun, rel=1e-6), n
            x = result.min_normal_x[n]
            assert np.linalg.norm(grasp.grasp_map() @ x - wrench) <= 1e-9 * (
                1 + np.linalg.norm(wrench)
            )
            # Inside the cones up to the round-off of an interior-point optimum on their
            # boundary; a row the batch left to solve() (near the feasibility boundary) is that
            # answer, accepted at solve()'s own tolerance.
            tol = CHECK_TOL if np.array_equal(x, socp.x) else 1e-12
            assert grasp.cone_margin(x) >= -tol * (1 + np.linalg.norm(x)), n
    return counts


def test_random_pcwf_grasps_match_per_grasp():
    rng = np.random.default_rng(1)
    counts = _compare(*_ball(rng, 120, 3), mu=0.5)
    assert 0 < counts["closure"] < 120 and counts["bhm"] > 0 and counts["min_normal"] > 0
    counts = _compare(*_ball(rng, 60, 4), mu=rng.uniform(0.3, 1.0, size=(60, 4)))
    assert counts["closure"] > 0


def test_margins_within_the_stated_tolerance_of_a_tight_reference(monkeypatch):
    """The margins to 1e-10 + 1e-7·|t| (BatchResult.margin) of Clarabel's SOCP solved to 1e-13
    (the per-grasp default, 1e-9, is itself off by more on some grasps)."""
    import grasp_forces.grasp as grasp_module
    from grasp_forces.conic import solve_conic

    monkeypatch.setattr(
        grasp_module, "solve_conic", lambda *a, **kw: solve_conic(*a, **{**kw, "tol": 1e-13})
    )
    rng = np.random.default_rng(8)
    for k, n in ((3, 150), (4, 100)):
        positions, normals = _ball(rng, n, k)
        result = evaluate(positions, normals, mu=0.5)
        for i in range(n):
            grasp = Grasp.from_arrays(positions[i], normals[i], mu=0.5)
            reference = grasp.internal_force_margin()
            assert abs(result.margin[i] - reference) <= 1e-10 + 1e-7 * abs(reference), (k, i)


def test_degenerate_grasps():
    rng = np.random.default_rng(2)
    counts = _compare(*_collinear(rng, 30, 3), mu=0.5)
    assert counts["closure"] == 0
    counts = _compare(*_ball(rng, 30, 2), mu=0.5)  # two point contacts with friction
    assert counts["closure"] == 0


def test_nearly_collinear_grasps_rank_and_sigma_min():
    """Contacts within 1e-12 … 1e-3 m of a line: ranks on both sides of the rank rule's
    threshold and σ_min too small to certify rank 6 from the singular-value bounds, so the
    rank comes from the singular values themselves; rank, σ_min and verdict as per grasp."""
    rng = np.random.default_rng(7)
    positions, normals = _collinear(rng, 40, 4)
    positions[:, :, 1:] += 10.0 ** rng.uniform(-12, -3, size=(40, 1, 1)) * rng.normal(
        size=(40, 4, 2)
    )
    result = evaluate(positions, normals, mu=0.5)
    ranks = set()
    for n in range(len(positions)):
        grasp = Grasp.from_arrays(positions[n], normals[n], mu=0.5)
        ranks.add(grasp.rank)
        assert result.rank[n] == grasp.rank, n
        # Both SVDs are accurate to O(ε)‖G‖ (about 1e-16 here), not relative to a tiny σ_min.
        assert result.sigma_min[n] == pytest.approx(grasp.sigma_min(), rel=1e-8, abs=1e-13), n
        assert result.closure[n] == grasp.force_closure(), n
    assert ranks == {5, 6}


def test_soft_fingers_and_limits():
    rng = np.random.default_rng(3)
    counts = _compare(*_ball(rng, 40, 2), model="sf", mu=0.8, torsional_mu=0.005)
    assert counts["bhm"] > 0
    counts = _compare(*_ball(rng, 60, 3), mu=0.8, f_max=rng.uniform(5.0, 40.0, size=(60, 3)))
    assert counts["bhm"] > 0 and counts["min_normal"] > 0


@pytest.mark.parametrize("load", [1e4, 1e8])
def test_large_loads_never_disagree_with_an_answer(load):
    """At large loads (PCWF with limits on some contacts): wherever the per-grasp API
    finds the BHM or min-Σf_n forces the batch finds the same, and every batch answer
    passes the per-grasp acceptance check (wrench balance and cone distance, in N)."""
    rng = np.random.default_rng(5)
    wrench = load * WRENCH / np.linalg.norm(WRENCH)
    positions, normals = _ball(rng, 40, 4)
    limits = np.where(rng.uniform(size=(40, 4)) < 0.3, 10.0 * load, np.inf)
    result = evaluate(positions, normals, mu=0.8, f_max=limits, wrench=wrench)
    assert result.bhm_x is not None and result.bhm_status is not None
    assert result.min_normal_x is not None and result.min_normal_status is not None
    tol = 1e-6 * (1.0 + np.linalg.norm(wrench))
    answered = 0
    for n in range(len(positions)):
        grasp = Grasp.from_arrays(
            positions[n],
            normals[n],
            mu=0.8,
            f_max=[None if np.isinf(f) else f for f in limits[n]],
        )
        for status, x, method, objective in (
            (result.bhm_status[n], result.bhm_x[n], "bhm-newton", "bhm"),
            (result.min_normal_status[n], result.min_normal_x[n], "socp", "min_normal"),
        ):
            # BHM against a tight solve: at these loads solve()'s default test stops ~1e-5 away.
            tight = {"tol": 1e-12} if objective == "bhm" else {}
            reference = solve(grasp, wrench, method, objective, **tight)
            if reference.success:
                assert status == "optimal", (n, method)
                scale = np.linalg.norm(reference.x)
                if objective == "bhm":
                    assert np.linalg.norm(x - reference.x) <= 1e-6 * scale, n
            if status == "optimal":
                answered += 1
                assert np.linalg.norm(grasp.grasp_map() @ x - wrench) <= tol, (n, method)
                assert grasp.cone_margin(x) >= -tol, (n, method)
    assert answered > 0


def test_verdict_only_matches_force_closure_and_bounds_the_margin():
    """margin=False: the per-grasp verdicts (random, collinear and two-contact grasps), and a
    margin bound on the proven side: a lower bound (≤ the max margin) where force closure, an
    upper bound (≥ it) elsewhere."""
    rng = np.random.default_rng(6)
    cases = [_ball(rng, 150, 3), _ball(rng, 80, 4), _collinear(rng, 20, 3), _ball(rng, 20, 2)]
    closures = 0
    for positions, normals in cases:
        verdict = evaluate(positions, normals, mu=0.5, margin=False)
        full = evaluate(positions, normals, mu=0.5)
        for n in range(len(positions)):
            grasp = Grasp.from_arrays(positions[n], normals[n], mu=0.5)
            assert verdict.closure[n] == grasp.force_closure(), n
        closures += verdict.closure.sum()
        tol = 1e-10 + 1e-7 * np.abs(full.margin)
        fc = verdict.closure
        assert (verdict.margin[fc] > 1e-9).all() and (
            verdict.margin[fc] <= full.margin[fc] + tol[fc]
        ).all()
        rest = ~fc & (full.rank == 6)
        assert (verdict.margin[rest] >= full.margin[rest] - tol[rest]).all()
    assert closures > 0


def test_bad_input_names_the_field():
    positions, normals = _ball(np.random.default_rng(4), 2, 3)
    with pytest.raises(ValueError, match="normals"):
        evaluate(positions, normals[:, :2])
    with pytest.raises(ValueError, match=r"mu\[1, 2\]"):
        evaluate(positions, normals, mu=[[0.5, 0.5, 0.5], [0.5, 0.5, -1.0]])
    with pytest.raises(ValueError, match="torsional_mu"):
        evaluate(positions, normals, model="sf")
    with pytest.raises(ValueError, match="wrench"):
        evaluate(positions, normals, wrench=[1.0, 2.0])
    with pytest.raises(ValueError, match="margin"):
        evaluate(positions, normals, wrench=WRENCH, margin=False)


@pytest.mark.parametrize("model", ["pcwf", "sf"])
def test_parallel_normals_have_no_internal_force(model):
    """Every normal along +z: Σ f_n is the wrench's z force, so no internal force has Σ f_n = 1
    (margin −inf, not force closure), whatever k — where the dual program's rows lose rank."""
    rng = np.random.default_rng(11)
    for k in (5, 6, 7, 8):
        positions = rng.uniform(-0.05, 0.05, size=(40, k, 3))
        normals = np.tile([0.0, 0.0, 1.0], (40, k, 1))
        for margin in (True, False):
            result = evaluate(
                positions, normals, mu=0.5, model=model, torsional_mu=0.005, margin=margin
            )
            assert not result.closure.any(), (k, margin)
            if margin:
                assert np.all(result.margin == -np.inf), k
        grasp = Grasp.from_arrays(positions[0], normals[0], mu=0.5, model=model,
                                  torsional_mu=[0.005] * k if model == "sf" else None)  # fmt: skip
        assert not grasp.force_closure() and grasp.internal_force_margin() == -np.inf


def test_force_closure_at_the_threshold_is_never_reported_infeasible():
    """A force-closure grasp (margin 3.4e-9, just above the 1e-9 threshold) balances every
    wrench when the forces are unlimited: the batch defers to solve() rather than report a
    proof of infeasibility that only rounding could give."""
    positions = np.array([
        [0.0026582742646600235, 0.013468778161526734, -0.03326291889031919],
        [-0.012731300571221177, -0.04630678242599268, -0.013798192140928608],
        [-0.0009845032202972005, 0.011158987113706205, -0.03701998910469201],
        [-0.007635810378052421, 0.03814162478896625, -0.009457750988600843],
        [0.023203261719309438, 0.012925831198825474, -0.03878667499727284],
        [0.007259652485398987, 0.022681111752783423, -0.033163070879970266],
    ])  # fmt: skip
    normals = np.array([
        [-0.1619708495102709, -0.34990740350759847, 0.9226755946048925],
        [0.5304290210627035, 0.8422571749795783, 0.09616602731673062],
        [0.3791028793385797, -0.5072105496043146, 0.7739628319546668],
        [0.37468985824560364, -0.9259847028069718, 0.04647408197451269],
        [-0.31379549552880814, -0.6692003217303064, 0.6735750265426149],
        [0.05663544117884662, -0.6262002538454191, 0.7776025134259857],
    ])  # fmt: skip
    wrench = [1.1706575223328752, 1.3166053796212598, 0.1284155193544645,
              -0.8758964649340331, 1.9879460475125286, -1.6304143894706744]  # fmt: skip
    result = evaluate(positions[None], normals[None], mu=0.37968202757094677, wrench=wrench)
    assert result.closure[0]
    assert result.bhm_status is not None and result.min_normal_status is not None
    assert result.bhm_status[0] != "infeasible" and result.min_normal_status[0] != "infeasible"


def test_symmetric_grasps_whose_least_norm_internal_force_vanishes():
    """A regular tetrahedron and an octahedron of contacts: the normals and their moments sum
    to zero, so the dual program's right-hand side vanishes (its least-norm start is x = 0);
    the margins are still the per-grasp ones."""
    tetrahedron = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]) / np.sqrt(3)
    octahedron = np.vstack((np.eye(3), -np.eye(3)))
    for directions in (tetrahedron, octahedron):
        positions, normals = 0.05 * directions, -directions
        result = evaluate(positions[None], normals[None], mu=0.5)
        grasp = Grasp.from_arrays(positions, normals, mu=0.5)
        assert result.closure[0] == grasp.force_closure()
        reference = grasp.internal_force_margin()
        assert result.margin[0] == pytest.approx(reference, rel=1e-6, abs=1e-9)
