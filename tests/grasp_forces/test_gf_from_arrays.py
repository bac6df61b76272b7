"""Grasp.from_arrays against Grasp([Contact ...]), the full-rank certificate and the scalar cone margin."""

import numpy as np
import pytest

from grasp_forces import Contact, Grasp, solve
from grasp_forces.grasp import full_rank_certified, numerical_rank


def random_arrays(rng, k):
    positions = rng.normal(size=(k, 3)) * 0.05
    normals = rng.normal(size=(k, 3)) * rng.uniform(
        0.5, 2.0, size=(k, 1)
    )  # not unit: normalised by both
    models = rng.choice(["fp", "pcwf", "sf"], size=k).tolist()
    mu = rng.uniform(0.2, 1.0, size=k)
    mu_t = [float(rng.uniform(1e-3, 1e-2)) if m == "sf" else None for m in models]
    f_max = [float(rng.uniform(5, 50)) if rng.random() < 0.5 else None for _ in range(k)]
    return positions, normals, models, mu, mu_t, f_max


@pytest.mark.parametrize("seed", range(20))
@pytest.mark.parametrize("with_tangents", [False, True])
def test_from_arrays_matches_contacts(seed, with_tangents):
    rng = np.random.default_rng(seed)
    k = int(rng.integers(1, 11))
    positions, normals, models, mu, mu_t, f_max = random_arrays(rng, k)
    normals[0] = [0.95, 0.1, 0.0] if k > 1 else normals[0]  # the e_y branch of the default tangent
    tangents = rng.normal(size=(k, 3)) if with_tangents else None
    fast = Grasp.from_arrays(
        positions, normals, mu=mu, model=models, torsional_mu=mu_t, tangents=tangents, f_max=f_max
    )
    slow = Grasp(
        [
            Contact(
                positions[i],
                normals[i],
                mu=mu[i],
                model=models[i],
                torsional_mu=mu_t[i],
                tangent=None if tangents is None else tangents[i],
                f_max=f_max[i],
            )
            for i in range(k)
        ]
    )
    np.testing.assert_allclose(fast.grasp_map(), slow.grasp_map(), rtol=0, atol=1e-15)
    np.testing.assert_allclose(
        fast.grasp_map(), np.hstack([c.grasp_map() for c in slow.contacts]), rtol=0, atol=1e-15
    )
    np.testing.assert_array_equal(fast.offsets, slow.offsets)
    np.testing.assert_array_equal(fast.normal_indices, slow.normal_indices)
    assert fast.rank == slow.rank
    for a, b in zip(fast.contacts, slow.contacts):
        np.testing.assert_allclose(a.frame, b.frame, rtol=0, atol=1e-15)
        np.testing.assert_allclose(a.normal, b.normal, rtol=0, atol=1e-15)
        assert (a.model, a.mu, a.torsional_mu, a.f_max) == (b.model, b.mu, b.torsional_mu, b.f_max)
        assert not a.frame.flags.writeable and not a.position.flags.writeable
    np.testing.assert_array_equal(fast.cones.vals, slow.cones.vals)
    np.testing.assert_array_equal(fast.cones.b, slow.cones.b)
    for _ in range(5):
        x = rng.normal(size=fast.m)
        np.testing.assert_allclose(fast.cone_margins(x), slow.cone_margins(x), rtol=0, atol=1e-14)


def test_from_arrays_solves_like_contacts():
    angles = 2 * np.pi * np.arange(3) / 3
    outward = np.column_stack((np.cos(angles), np.sin(angles), np.zeros(3)))
    fast = Grasp.from_arrays(0.05 * outward, -outward, mu=0.5, model="sf", torsional_mu=0.005)
    slow = Grasp([Contact(0.05 * u, -u, mu=0.5, model="sf", torsional_mu=0.005) for u in outward])
    wrench = [0.1, 0, 9.81, 0, 0.01, 0]
    for method in ("socp", "bhm-newton"):
        a, b = solve(fast, wrench, method), solve(slow, wrench, method)
        assert a.success and b.success
        np.testing.assert_allclose(a.x, b.x, atol=1e-7)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"positions": [[0, 0, 0]] * 2, "normals": [[0, 0, 1]]}, "normals"),
        ({"positions": [[0, 0]], "normals": [[0, 0, 1]]}, "positions"),
        ({"positions": np.zeros((0, 3)), "normals": np.zeros((0, 3))}, "positions"),
        ({"positions": [[0, 0, np.nan]], "normals": [[0, 0, 1]]}, "positions"),
        ({"positions": [[0, 0, 0], [0, 0, 1]], "normals": [[0, 0, 1], [0, 0, 0]]}, r"normals\[1\]"),
        ({"positions": [[0, 0, 0]], "normals": [[0, 0, np.inf]]}, "normals"),
        ({"positions": [[0, 0, 0]], "normals": [[0, 0, 1]], "mu": -1}, r"mu\[0\]"),
        ({"positions": [[0, 0, 0]] * 2, "normals": [[0, 0, 1]] * 2, "mu": [0.5]}, "mu"),
        ({"positions": [[0, 0, 0]], "normals": [[0, 0, 1]], "model": "soft"}, r"model\[0\]"),
        ({"positions": [[0, 0, 0]], "normals": [[0, 0, 1]], "model": "sf"}, r"torsional_mu\[0\]"),
        (
            {"positions": [[0, 0, 0]], "normals": [[0, 0, 1]], "model": "sf", "torsional_mu": 0.0},
            r"torsional_mu\[0\]",
        ),
        ({"positions": [[0, 0, 0]], "normals": [[0, 0, 1]], "f_max": [np.nan]}, r"f_max\[0\]"),
        (
            {"positions": [[0, 0, 0]], "normals": [[0, 0, 1]], "tangents": [[0, 0, 2]]},
            r"tangents\[0\]",
        ),
        ({"positions": [[0, 0, 0]], "normals": [[0, 0, 1]], "tangents": [[1, 0]]}, "tangents"),
    ],
)
def test_from_arrays_bad_input_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=f"^{field}"):
        Grasp.from_arrays(**kwargs)


def test_full_rank_certificate_agrees_with_the_svd_rule():
    rng = np.random.default_rng(1)
    for _ in range(200):
        k = int(rng.integers(1, 7))
        positions, normals, models, mu, mu_t, _ = random_arrays(rng, k)
        grasp = Grasp.from_arrays(positions, normals, mu=mu, model=models, torsional_mu=mu_t)
        G = grasp.grasp_map()
        svd_rank = numerical_rank(np.linalg.svd(G, compute_uv=False))
        if full_rank_certified(G):
            assert svd_rank == 6
        assert grasp.rank == svd_rank
    two_points = Grasp([Contact([0, -0.05, 0], [0, 1, 0]), Contact([0, 0.05, 0], [0, -1, 0])])
    assert not full_rank_certified(two_points.G) and two_points.rank == 5
    nearly = np.hstack((np.eye(6)[:, :5], np.eye(6)[:, 5:] * 1e-12))
    assert not full_rank_certified(nearly)


@pytest.mark.filterwarnings("ignore:overflow")
def test_compiled_cone_margin_matches_the_array_version():
    rng = np.random.default_rng(2)
    positions, normals, models, mu, mu_t, f_max = random_arrays(rng, 8)
    grasp = Grasp.from_arrays(
        positions, normals, mu=mu, model=models, torsional_mu=mu_t, f_max=f_max
    )
    for _ in range(100):
        x = rng.normal(size=grasp.m) * 10
        # The same formulas; μ m_n/μ_t is rounded in another order (an ulp of the margin).
        expected = float(grasp.cone_margins(x).min())
        assert grasp.cone_margin(x) == pytest.approx(expected, rel=1e-15, abs=1e-13)
    x = np.zeros(grasp.m)
    x[3] = np.nan
    assert np.isnan(grasp.cone_margin(x))
    huge = np.full(grasp.m, 1e200)  # xᵀx overflows: the array version decides
    assert grasp.cone_margin(huge) == float(grasp.cone_margins(huge).min())
