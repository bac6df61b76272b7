"""``"sdp"`` on Φ at every load 1e-6…1e9 N: socp's verdict and Newton's optimum.

References: the SOCP's verdict, and Φ of Newton's optimum (the Python loop to tol 1e-14),
on random four-contact grasps where Φ's SDP posed in newtons was refused at 1e9 N (one with
force limits, refused below 1 N), and on random grasps of two to six contacts where it was
refused from 1e7 N (docs/bhm.md, "The SDP").
"""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.grasps import random_grasp
from grasp_forces import Contact, Grasp, solve

#: Wrench scales (N), with 3e8 N where the SDP in newtons ended with a numerical error.
SCALES = (1e-6, 1e-3, 1.0, 1e3, 1e6, 1e7, 1e8, 3e8, 1e9)


def random_cases(seed: int, count: int, most: int | None = None) -> list:
    """(grasp, wrench at 1 N) pairs: PCWF and SF in turn, four contacts or (``most``) a number
    drawn up to ``most`` from the fewest that can be force closure (3 PCWF, 2 SF), each load a
    unit-scale force with a moment of 5 % of it (N·m)."""
    rng = np.random.default_rng(seed)
    cases = []
    for j in range(count):
        model = "pcwf" if j % 2 == 0 else "sf"
        k = 4 if most is None else int(rng.integers(3 if model == "pcwf" else 2, most + 1))
        grasp = random_grasp(rng, k, model)
        cases.append((grasp, np.concatenate((rng.normal(size=3), 0.05 * rng.normal(size=3)))))
    return cases


CASES = random_cases(2026, 4)


def with_limits(grasp, f_max: float):
    """``grasp`` with f_max = ``f_max`` N on every other contact (the first, the third, …)."""
    return Grasp(
        [
            Contact(
                c.position,
                c.normal,
                mu=c.mu,
                model=c.model,
                torsional_mu=c.torsional_mu,
                tangent=c.tangent,
                f_max=f_max if i % 2 == 0 else None,
            )
            for i, c in enumerate(grasp.contacts)
        ]
    )


def check_sweep(grasp, load, limit=None):
    """socp's verdict and Newton's Φ to 1e-6 at every scale of :data:`SCALES`; ``limit``: f_max
    on every other contact at ``limit`` × the load's force."""
    for s in SCALES:
        wrench = s * load
        if limit is not None:
            grasp = with_limits(grasp, limit * s * float(np.linalg.norm(load[:3])))
        verdict = solve(grasp, wrench, "socp").status
        newton = solve(grasp, wrench, "bhm-newton", tol=1e-14, history=True)
        assert verdict == newton.status == "optimal", (s, newton.message)
        sol = solve(grasp, wrench, "sdp")
        assert sol.status == verdict, (s, sol.message)
        assert sol.fun == pytest.approx(newton.fun, rel=1e-6), (s, sol.message)


@pytest.mark.parametrize("index", range(len(CASES)))
def test_phi_sdp_at_every_wrench_scale(index):
    check_sweep(*CASES[index])


def test_phi_sdp_with_force_limits_at_every_wrench_scale():
    """An SF grasp with f_max at 10 × the load on two of four contacts, where the SDP in
    newtons ended with a numerical error below 1 N and Clarabel stopped short of its
    tolerances in units of √F and F^¾ at 1e8 N."""
    check_sweep(*random_cases(2026, 6)[5], limit=10.0)


def test_phi_sdp_on_random_grasps_at_every_wrench_scale():
    for grasp, load in random_cases(21, 30, 6):
        check_sweep(grasp, load)
