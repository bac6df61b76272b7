"""bhm's gradient flow near an optimum it cannot improve in floating point.

The case is replayed from the simulation (`cosam demo --lam 1`, t ≈ 2.5 s): two soft
fingers nearly antipodal on a 40 mm ball (μ = 0.5, μ_t = 2.5 mm), the object's weight,
warm-started at the previous tick's optimum. Near ‖D‖_F ≈ 1e-8 the computed direction is
round-off (∇Φᵀd > 0 although −‖D‖² is expected), so an absolute stop ‖D‖_F ≤ 1e-9 is not
a reliable test there: the flow stops by ‖D‖_F ≤ tol · ‖∇Φ‖ (or, when no step is
accepted, by the step-underflow test of :func:`roundoff_stationary`). The reference
optimum is bhm-newton's and the SDP's.
"""

from __future__ import annotations

import numpy as np
import pytest

from grasp_forces import Contact, Grasp, solve
from grasp_forces.bhm.flow import ROUNDOFF_STATIONARY, roundoff_stationary

POSITIONS = [
    [2.44892140375376e-18, -0.03999392160186585, 0.0006973054594709879],
    [-6.43151328786829e-18, 0.03999392265982665, -0.0006972447775379063],
]
NORMALS = [
    [-6.1223035093844e-17, 0.9998480400466463, -0.0174326364867747],
    [1.6078783219670728e-16, -0.9998480664956665, 0.017431119438447662],
]
TANGENTS = [
    [-1.6747710148360826e-16, 0.0174326364867747, 0.9998480400466463],
    [-1.1294146029490123e-16, 0.017431119438447662, 0.9998480664956665],
]
WRENCH = np.array(
    [-1.0278644172187537e-21, 8.088459753667789e-06, 0.980999999966656, 0.0, 0.0, 0.0]
)
WARM = np.array(
    [
        0.49042746907244816,
        2.3633049757704794e-16,
        2.5178039075073744,
        1.188778246301028e-18,
        0.4904274690724481,
        -1.5467031591743473e-16,
        2.5348964601498616,
        -1.2132490297650886e-18,
    ]
)


@pytest.fixture(scope="module")
def antipodal():
    return Grasp(
        [
            Contact(p, n, mu=0.5, model="sf", torsional_mu=0.0025, tangent=t)
            for p, n, t in zip(POSITIONS, NORMALS, TANGENTS)
        ]
    )


def test_warm_started_flow_at_round_off_is_optimal(antipodal):
    sol = solve(antipodal, WRENCH, "bhm", warm_start=WARM)
    assert sol.status == "optimal", sol.message
    assert "‖∇Φ‖" in sol.message or "round-off" in sol.message  # the relative or the underflow stop
    newton = solve(antipodal, WRENCH, "bhm-newton")
    sdp = solve(antipodal, WRENCH, "sdp", objective="bhm")
    assert newton.success and sdp.success
    scale = 1.0 + np.abs(newton.x).max()
    assert np.abs(sol.x - newton.x).max() <= 1e-7 * scale
    assert abs(sol.fun - newton.fun) <= 1e-12 * abs(newton.fun)
    assert abs(sol.fun - sdp.fun) <= 1e-6 * abs(sdp.fun)
    assert sol.residual <= 1e-10


@pytest.mark.parametrize("step", ["bb", "doubling"])
@pytest.mark.parametrize("warm", [True, False])
def test_below_every_reachable_tol_the_flow_ends_at_the_round_off_stop(antipodal, step, warm):
    """tol = 1e-20 is below the round-off floor of ‖D‖_F (≈ 1e-16 ‖∇Φ‖ at best), so the flow can
    only stop when no step is accepted: the step-underflow branch, which must find the point
    stationary to √ε and return the optimum of bhm-newton and the SDP."""
    sol = solve(antipodal, WRENCH, "bhm", warm_start=WARM if warm else None, step=step, tol=1e-20)
    assert sol.status == "optimal", sol.message
    assert "round-off" in sol.message, sol.message
    assert sol.info["stationarity"] <= ROUNDOFF_STATIONARY
    newton = solve(antipodal, WRENCH, "bhm-newton", tol=1e-14)
    sdp = solve(antipodal, WRENCH, "sdp", objective="bhm")
    assert newton.success and sdp.success
    assert np.abs(sol.x - newton.x).max() <= 1e-7 * (1.0 + np.abs(newton.x).max())
    assert abs(sol.fun - newton.fun) <= 1e-12 * abs(newton.fun)
    assert abs(sol.fun - sdp.fun) <= 1e-6 * abs(sdp.fun)
    assert sol.residual <= 1e-10


@pytest.mark.parametrize(
    ("metric", "projection"),
    [
        ("barrier", "reduced"),
        ("frobenius", "reduced"),
        ("frobenius", "block"),
        ("frobenius", "direct"),
    ],
)
def test_every_projection_ends_optimal_from_the_warm_start_and_cold(antipodal, metric, projection):
    newton = solve(antipodal, WRENCH, "bhm-newton")
    for warm in (WARM, None):
        sol = solve(antipodal, WRENCH, "bhm", warm_start=warm, metric=metric, projection=projection)
        assert sol.status == "optimal", sol.message
        assert np.abs(sol.x - newton.x).max() <= 1e-7 * (1.0 + np.abs(newton.x).max())


def test_roundoff_stationary_rule():
    metric = np.full(4, 2.0)
    g = np.array([1.0, -2.0, 0.5, 3.0])
    # A genuine descent direction with ‖D‖ a visible fraction of ‖∇Φ‖: not stationary.
    d = -g / metric
    norm2 = float(d @ (metric * d))
    stationary, r = roundoff_stationary(g, norm2, metric)
    assert not stationary and r == pytest.approx(1.0)
    # The same direction scaled to ‖D‖/‖∇Φ‖ ≤ √ε: at round-off.
    small = 0.5 * ROUNDOFF_STATIONARY * d
    assert roundoff_stationary(g, float(small @ (metric * small)), metric)[0]
    # A direction that does not descend (∇Φᵀd > 0) but with r = 5e-7 > √ε: an error, not an optimum.
    tilted = 1e-6 * np.array([1.0, 0.0, 0.0, 0.0])
    assert g @ tilted > 0
    stationary, r = roundoff_stationary(g, float(tilted @ (metric * tilted)), metric)
    assert not stationary and r == pytest.approx(5.3e-7, rel=1e-2)
