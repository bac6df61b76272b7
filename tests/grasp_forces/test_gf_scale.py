"""Scale invariance: the same verdict at every force and length scale, exact scaling of the
homogeneous optima, and Φ's SI optimum at every load (docs/grasp_forces.md, "Scale";
docs/bhm.md, "Scale")."""

import numpy as np
import pytest
from scipy.optimize import brentq

from grasp_forces import Contact, Grasp, solve

FORCE_SCALES = (1e-6, 1e-3, 1.0, 1e3, 1e6, 1e9)
LENGTH_SCALES = (1e-4, 1e-2, 1.0, 1e3)
#: (method, objective, power of the scale in the optimal value; None: not homogeneous)
METHODS = (
    ("socp", "min_normal", 1),
    ("socp", "min_norm", 2),
    ("lp", "min_normal", 1),
    ("qp", "min_norm", 2),
    ("bhm", "bhm", None),
    ("bhm-newton", "bhm", None),
    ("sdp", "bhm", None),
    ("sdp", "min_normal", 1),
)


def antipodal(size: float = 0.05, f_max: float | None = None) -> Grasp:
    return Grasp(
        [
            Contact([0, -size, 0], [0, 1, 0], mu=0.5, f_max=f_max),
            Contact([0, size, 0], [0, -1, 0], mu=0.5, f_max=f_max),
        ]
    )


def four_contacts(size: float = 0.05) -> Grasp:
    """Four PCWF contacts at seeded random points of a ball of radius ``size``, inward normals."""
    directions = np.random.default_rng(3).normal(size=(4, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    return Grasp.from_arrays(size * directions, -directions, mu=0.7)


#: The load of each grasp on a 5 cm object (N, N·m): two antipodal point contacts cannot
#: resist a moment about the line through them, so theirs is a pure force.
WRENCHES = {
    "antipodal": np.array([0.0, 0.2, 1.0, 0.0, 0.0, 0.0]),
    "four_contacts": np.array([0.3, -0.2, 1.0, 0.01, -0.02, 0.005]),
}


def sweep(make, wrench_of, scales):
    """{(method, objective): [Solution per scale]}."""
    return {(m, o): [solve(make(s), wrench_of(s), m, o) for s in scales] for m, o, _ in METHODS}


@pytest.mark.parametrize("make", [antipodal, four_contacts])
def test_force_scale_changes_no_verdict_and_scales_the_optimum_exactly(make):
    """The homogeneous objectives; Φ's optimum changes shape with the load (test below)."""
    grasp, load = make(), WRENCHES[make.__name__]
    results = sweep(lambda s: grasp, lambda s: s * load, FORCE_SCALES)
    for (method, objective, power), sols in zip(METHODS, results.values()):
        if power is None:
            continue
        reference = sols[FORCE_SCALES.index(1.0)]
        assert reference.success, (method, objective, reference.message)
        for s, sol in zip(FORCE_SCALES, sols):
            assert sol.status == reference.status, (method, objective, s, sol.message)
            assert sol.fun / s**power == pytest.approx(reference.fun, rel=1e-6), (
                method,
                objective,
                s,
            )


def antipodal_phi_optimum(load: float, mu: float = 0.5) -> tuple[float, float]:
    """(f_n, a − t) of Φ's optimum for two antipodal PCWF contacts holding ``load`` N along z.

    Each contact carries t = load/2 tangentially and the same f_n; with a = μ f_n its block
    has eigenvalues a, a ± t, so Φ = 2 (3a + 1/a + 2a/(a² − t²)) (W_p = W_i = I), and the
    optimum solves dΦ/da = 0: 3 − 1/a² − 2(a² + t²)/(a² − t²)² = 0, here for e = a − t > 0
    (bracketed: the left side tends to −∞ as e → 0 and is positive at e = 10).
    """
    t = load / 2.0

    def slope(e):
        a = t + e
        return 3.0 - 1.0 / a**2 - 2.0 * (a * a + t * t) / (e * (2.0 * t + e)) ** 2

    e = brentq(slope, 1e-9, 10.0, xtol=1e-300, rtol=4 * np.finfo(float).eps)
    return (t + e) / mu, e


#: Loads (N) on both sides of 2^-10.5 and 2^13.5 N, the edges of the band inside which Φ
#: used to be solved in newtons while outside a different function was minimised.
PHI_LOADS = (
    1e-6,
    6.8e-4,
    7.0e-4,
    1.0,
    9.81,
    1.1e4,
    11505.0,
    11666.0,
    1.2e4,
    1e5,
    1e6,
    1e7,
    1e8,
    1e9,
)


def margin_tolerance(fn: float, e: float, floor: float) -> float:
    """Relative accuracy attainable for the margin e = μ f_n − t: it is the difference of two
    numbers of size f_n, each known to ε f_n at best, so its relative error is of order
    ε f_n / e (4 ε f_n / e covers the few roundings of μ f_n − t), and never below ``floor``."""
    return max(floor, 4.0 * np.finfo(float).eps * fn / e)


@pytest.mark.parametrize(
    ("method", "options", "fn_rel", "margin_rel", "max_load"),
    [
        ("bhm-newton", {"tol": 1e-14}, 1e-12, 1e-6, 1e9),
        ("bhm-newton", {}, 1e-7, None, 1e9),
        ("bhm", {}, 1e-10, 1e-6, 1e9),
        ("sdp", {}, 1e-4, None, 1e9),
    ],
)
def test_phi_optimum_is_the_si_one_at_every_load(method, options, fn_rel, margin_rel, max_load):
    """Against the closed form of antipodal_phi_optimum: f_n, and the distance μ f_n − t from the
    cone boundary (1/load of f_n at large loads: the part a change of units would move)."""
    grasp = antipodal()
    for load in (load for load in PHI_LOADS if load <= max_load):
        fn, e = antipodal_phi_optimum(load)
        sol = solve(grasp, [0, 0, load, 0, 0, 0], method, **options)
        assert sol.success, (load, sol.message)
        np.testing.assert_allclose(sol.normal_forces, fn, rtol=fn_rel, err_msg=str(load))
        if margin_rel is not None:
            rtol = margin_tolerance(fn, e, margin_rel)
            np.testing.assert_allclose(
                0.5 * sol.normal_forces - load / 2, e, rtol=rtol, err_msg=str(load)
            )


def test_phi_at_the_edge_of_double_precision():
    """At 1e9 N the optimum sits 1e-9 of f_n inside the cone: the flow reaches f_n to round-off,
    Newton (default tol 1e-8) to 1e-10 and Clarabel to its tolerance (1e-9)."""
    load = 1e9
    fn, _ = antipodal_phi_optimum(load)
    for method, rtol in (("bhm", 1e-12), ("bhm-newton", 1e-10), ("sdp", 1e-8)):
        sol = solve(antipodal(), [0, 0, load, 0, 0, 0], method)
        assert sol.status == "optimal", (method, sol.message)
        np.testing.assert_allclose(sol.normal_forces, fn, rtol=rtol, err_msg=method)


def test_phi_of_four_contacts_at_large_loads():
    """The random four-contact grasp at 1e6…1e9 N: Newton's optimum, compiled (default) and in
    Python to tol 1e-14, against Clarabel's SDP: the same Φ to 1e-6 at every load, and x to
    1e-5 up to 1e8 N (at 1e9 N Φ is flat to 1e-7 across 1e-4 of x, and the SDP stops there)."""
    grasp = four_contacts()
    for s in (1e6, 1e7, 1e8, 1e9):
        wrench = s * WRENCHES["four_contacts"]
        compiled = solve(grasp, wrench, "bhm-newton")
        tight = solve(
            grasp, wrench, "bhm-newton", tol=1e-14, history=True
        )  # history: the Python loop
        assert compiled.status == tight.status == "optimal", (s, compiled.message, tight.message)
        scale = np.abs(tight.x).max()
        assert np.abs(compiled.x - tight.x).max() <= 1e-7 * scale, s
        sdp = solve(grasp, wrench, "sdp")
        assert sdp.status == "optimal", (s, sdp.message)
        assert sdp.fun == pytest.approx(tight.fun, rel=1e-6), s
        assert np.abs(sdp.x - tight.x).max() <= (1e-5 if s <= 1e8 else 1e-3) * scale, s


@pytest.mark.parametrize("make", [antipodal, four_contacts])
def test_object_size_changes_no_verdict_and_no_optimum(make):
    """Positions × L and moments × L: the same forces solve the same problem."""
    load = WRENCHES[make.__name__]

    def wrench(L):
        return np.concatenate((load[:3], L * load[3:]))

    results = sweep(lambda L: make(0.05 * L), wrench, LENGTH_SCALES)
    for (method, objective, power), sols in zip(METHODS, results.values()):
        reference = sols[LENGTH_SCALES.index(1.0)]
        assert reference.success, (method, objective, reference.message)
        for L, sol in zip(LENGTH_SCALES, sols):
            assert sol.status == reference.status, (method, objective, L, sol.message)
            if power is not None:
                assert sol.fun == pytest.approx(reference.fun, rel=1e-6), (method, objective, L)


def test_an_infeasible_limit_is_infeasible_at_every_scale():
    """f_max below the m g/(2μ) each finger needs, scaled with the load: infeasible everywhere."""
    for s in FORCE_SCALES:
        grasp = antipodal(f_max=0.8 * s)
        for method, objective, _ in METHODS:
            sol = solve(grasp, [0, 0, s, 0, 0, 0], method, objective)
            assert sol.status == "infeasible", (method, objective, s, sol.message)


def test_contacts_at_1e10_m():
    """Two antipodal contacts at ±1e10 m hold the same load with the same forces as at ±5 cm."""
    load = WRENCHES["antipodal"]
    for method, objective, power in METHODS:
        reference, sol = (
            solve(antipodal(), load, method, objective),
            solve(antipodal(1e10), load, method, objective),
        )
        assert sol.status == reference.status == "optimal", (method, objective, sol.message)
        if power is not None:
            assert sol.fun == pytest.approx(reference.fun, rel=1e-6), (method, objective)


def soft_triple(size: float = 0.05, f_max: float | None = None) -> Grasp:
    """Three soft fingers 120° apart on a ball of radius ``size`` (μ_t = size / 10, a length)."""
    angles = np.array([0.0, 2.0, 4.0]) * np.pi / 3
    points = size * np.column_stack((np.cos(angles), np.sin(angles), np.zeros(3)))
    return Grasp(
        [
            Contact(p, -p / size, mu=0.6, model="sf", torsional_mu=size / 10, f_max=f_max)
            for p in points
        ]
    )


SOFT_LOAD = np.array([0.2, -0.1, 1.0, 0.004, -0.003, 0.006])


def test_soft_fingers_and_limits_scale_with_force_and_length():
    """SF spin moments (N·m, μ_t in m) and f_max (N) through both scales: Σ f_n ∝ F and xᵀx ∝ F²
    with the same verdict, and the same optimum for an object L times larger (moments × L)."""
    for make_f_max in (lambda s: None, lambda s: 2.0 * s):
        reference = {
            (m, o): solve(soft_triple(f_max=make_f_max(1.0)), SOFT_LOAD, m, o)
            for m, o, p in METHODS
            if p is not None
        }
        for s in FORCE_SCALES:
            grasp = soft_triple(f_max=make_f_max(s))
            for (method, objective), ref in reference.items():
                assert ref.success, (method, objective, ref.message)
                power = next(p for m, o, p in METHODS if (m, o) == (method, objective))
                sol = solve(grasp, s * SOFT_LOAD, method, objective)
                assert sol.status == "optimal", (method, objective, s, sol.message)
                assert sol.fun / s**power == pytest.approx(ref.fun, rel=1e-6), (
                    method,
                    objective,
                    s,
                )
        for L in LENGTH_SCALES:  # xᵀx mixes N and N·m, so only Σ f_n is the same at every L
            grasp = soft_triple(0.05 * L, f_max=make_f_max(1.0))
            wrench = np.concatenate((SOFT_LOAD[:3], L * SOFT_LOAD[3:]))
            for (method, objective), ref in reference.items():
                if objective != "min_normal":
                    continue
                sol = solve(grasp, wrench, method, objective)
                assert sol.status == "optimal", (method, objective, L, sol.message)
                assert sol.fun == pytest.approx(ref.fun, rel=1e-6), (method, objective, L)


#: Multiples of SOFT_LOAD for successive control ticks: its magnitude ‖f‖ + ‖τ‖/L (L = 5 cm)
#: crosses 2^3.5 N, where the force unit changes from 1 to 16 N, at about 9.58.
TICK_LOADS = (9.0, 9.3, 9.5, 9.7, 10.5, 9.6, 9.4, 9.0)


def unit_changes(previous: np.ndarray, wrench: np.ndarray) -> bool:
    """Whether the two wrenches lie on different sides of 2^3.5 N (docs/grasp_forces.md, "Scale")."""

    def magnitude(w):
        return np.linalg.norm(w[:3]) + np.linalg.norm(w[3:]) / 0.05

    return (magnitude(previous) < 2**3.5) != (magnitude(wrench) < 2**3.5)


@pytest.mark.parametrize(
    ("method", "objective"), [("socp", "min_normal"), ("qp", "min_norm"), ("bhm-newton", "bhm")]
)
def test_warm_started_ticks_across_a_change_of_force_unit(method, objective):
    """Each tick warm-started from the last gives the cold answer; qp's duals (in the units of the
    previous solve) are handed back only while the force unit stays the same."""
    grasp = soft_triple(f_max=40.0)
    previous = None
    for load in TICK_LOADS:
        wrench = load * SOFT_LOAD
        sol = solve(grasp, wrench, method, objective, warm_start=previous)
        cold = solve(grasp, wrench, method, objective)
        assert sol.status == cold.status == "optimal", (load, sol.message)
        assert np.abs(sol.x - cold.x).max() <= 1e-5 * (1.0 + np.abs(cold.x).max()), load
        if method == "qp" and previous is not None:
            assert sol.info["warm_started"] == (not unit_changes(previous.wrench, wrench)), load
        previous = sol


#: The barrier methods' sweep: wrench scales (N) and, per grasp, its load at 1 N.
SWEEP = (1e-6, 1e-3, 1.0, 1e3, 1e6, 1e7, 1e8, 1e9)
SWEEP_GRASPS = {
    "antipodal": (antipodal, np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])),
    "four_contacts": (four_contacts, WRENCHES["four_contacts"]),
    "soft_triple": (soft_triple, SOFT_LOAD),
}
#: Most iterations of the flow at any scale of the sweep. Measured: 22 (antipodal), 25
#: (soft_triple), 18–31 for four_contacts up to 1e6 N and 129–789 from 1e7 N, where every
#: contact's force lies within O(1) N of its cone at a load of 1e7 N and the redistribution of
#: load along the cones is a mode the first-order flow resolves slowly (docs/bhm.md,
#: "The barrier metric"); the paper's Frobenius flow ran into max_iter (20 000) from 1e4 N.
FLOW_ITERATIONS = {"antipodal": 40, "four_contacts": 1000, "soft_triple": 40}


@pytest.mark.parametrize("name", SWEEP_GRASPS)
def test_barrier_methods_at_every_wrench_scale(name):
    """bhm and sdp: socp's verdict, and Φ of Newton's optimum (the Python loop to tol 1e-14)
    to 1e-6, at every scale 1e-6…1e9 N; the flow's iterations bounded across the sweep."""
    make, load = SWEEP_GRASPS[name]
    grasp = make()
    iterations = []
    for s in SWEEP:
        wrench = s * load
        verdict = solve(grasp, wrench, "socp").status
        newton = solve(grasp, wrench, "bhm-newton", tol=1e-14, history=True)
        assert verdict == newton.status == "optimal", (s, newton.message)
        for method in ("bhm", "sdp"):
            sol = solve(grasp, wrench, method)
            assert sol.status == verdict, (method, s, sol.message)
            assert sol.fun == pytest.approx(newton.fun, rel=1e-6), (method, s)
            if method == "bhm":
                iterations.append(sol.nit)
    assert max(iterations) <= FLOW_ITERATIONS[name], iterations
