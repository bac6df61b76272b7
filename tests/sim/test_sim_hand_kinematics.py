"""MujocoFingerKinematics remembers the last kinematics: asked in any order, with repeated and
changed θ, it answers as a fresh instance does, and its answers are the caller's own arrays."""

from __future__ import annotations

import numpy as np
import pytest

from sim.hands.allegro import write_allegro_like
from sim.hands.kinematics import MujocoFingerKinematics
from sim.hands.loader import load_hand


@pytest.fixture(scope="module")
def hand(tmp_path_factory):
    _, spec = write_allegro_like(tmp_path_factory.mktemp("allegro"))
    return load_hand(spec, grasp="four")


def test_any_order_of_calls_answers_as_a_fresh_instance(hand):
    ik = MujocoFingerKinematics(hand)
    rng = np.random.default_rng(5)
    thetas = [
        [lo + rng.uniform(0.2, 0.8, len(lo)) * (hi - lo) for lo, hi in ik.joint_limits]
        for _ in range(3)
    ]
    for step in range(12):
        finger = int(rng.integers(len(hand.fingers)))
        theta = thetas[step % 3][finger]
        fresh = MujocoFingerKinematics(hand)
        J, g = ik.jacobian(finger, theta), ik.forward(finger, theta)
        # The other fingers' joints differ between the two (round-off of MuJoCo's com offsets).
        np.testing.assert_allclose(J, fresh.jacobian(finger, theta), rtol=0, atol=1e-14)
        np.testing.assert_allclose(g, fresh.forward(finger, theta), rtol=0, atol=1e-14)
        J[:] = np.nan  # the caller's array: the next answer does not share it
        assert np.isfinite(ik.jacobian(finger, theta)).all()
    with pytest.raises(ValueError, match="finite joint values"):
        ik.jacobian(0, np.full(len(ik.joint_limits[0][0]), np.nan))
