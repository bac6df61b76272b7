"""Object Motion Generator: references, their velocities, pose feedback and wrench."""

import numpy as np
import pytest
from scipy.linalg import expm

from motion.object_motion import ScrewMotion, StraightLineMotion, WaypointMotion, geodesic_reference
from motion.rigid import exp_se3

RNG = np.random.default_rng(2)


def body_velocity_fd(motion, t, h=1e-6):
    g = motion.reference(t)[0]
    D = (motion.reference(t + h)[0] - motion.reference(t - h)[0]) / (2 * h)
    X = np.linalg.inv(g) @ D
    return np.array([X[0, 3], X[1, 3], X[2, 3], X[2, 1], X[0, 2], X[1, 0]])


def test_straight_line_reference():
    start = exp_se3([0.1, 0, 0.2, 0.3, -0.2, 0.5])
    m = StraightLineMotion([0, 0, 0.1], 10.0, start_pose=start)
    g_end, V_end = m.reference(10.0)
    np.testing.assert_allclose(g_end[:3, 3] - start[:3, 3], [0, 0, 0.1], atol=1e-15)
    np.testing.assert_allclose(g_end[:3, :3], start[:3, :3], atol=1e-15)
    np.testing.assert_allclose(V_end, 0.0, atol=1e-15)
    for t in (0.5, 3.0, 7.2):
        np.testing.assert_allclose(m.reference(t)[1], body_velocity_fd(m, t), atol=1e-8)


def test_waypoints_pass_through_their_poses_with_consistent_velocity():
    poses = [exp_se3(RNG.normal(size=6) * 0.3) for _ in range(3)]
    m = WaypointMotion([0.0, 1.0, 2.5], poses)
    for t, g in zip([0.0, 1.0, 2.5], poses):
        np.testing.assert_allclose(m.reference(t)[0], g, atol=1e-12)
    for t in (0.3, 1.7):
        np.testing.assert_allclose(m.reference(t)[1], body_velocity_fd(m, t), atol=1e-7)
    with pytest.raises(ValueError, match="times"):
        WaypointMotion([0.0, 0.0], poses[:2])


def _twist_hat(xi):
    """ξ̂ (4×4) of ξ = (v, ω)."""
    v, (w0, w1, w2) = xi[:3], xi[3:]
    X = np.zeros((4, 4))
    X[:3, :3] = [[0.0, -w2, w1], [w2, 0.0, -w0], [-w1, w0, 0.0]]
    X[:3, 3] = v
    return X


def test_compiled_geodesic_is_the_matrix_exponential():
    rng = np.random.default_rng(17)
    for scale in (1.0, 1e-9, 0.0):  # θ = 0 and below 1e-8: the series coefficients
        for _ in range(5):
            g_k, xi = exp_se3(rng.normal(size=6)), rng.normal(size=6) * scale
            s, ds = rng.uniform(0.0, 1.0), rng.normal()
            g, V = np.empty((4, 4)), np.empty(6)
            geodesic_reference(g_k, xi, s, ds, g, V)
            np.testing.assert_allclose(g, g_k @ expm(s * _twist_hat(xi)), rtol=0, atol=1e-12)
            np.testing.assert_array_equal(V, ds * xi)


def test_feedback_drives_a_perturbed_object_onto_the_reference():
    m = ScrewMotion([0.0, 0.05, 0.0, 0.0, 0.0, 1.0], start_pose=np.eye(4), gain=2.0)
    g = exp_se3([0.01, -0.02, 0.005, 0.05, 0.02, -0.03])  # sensed pose off the reference
    dt = 1e-2
    for k in range(400):
        g = g @ exp_se3(m.target(k * dt, g).twist * dt)
    err = np.linalg.inv(g) @ m.reference(400 * dt)[0]
    assert np.linalg.norm(err - np.eye(4)) < 1e-3  # e^{-2·4} ≈ 3e-4 of the initial error


def test_gravity_compensation_wrench():
    m = StraightLineMotion(
        [0, 0, 0.1], 1.0, mass=0.3, com=[0.0, 0.0, 0.01], task_wrench=[0, 0, 0, 0, 0, 0.02]
    )
    g_po = exp_se3([0, 0, 0.1, 0.4, 0.2, -0.7])
    F = m.target(0.0, g_po).wrench
    np.testing.assert_allclose(g_po[:3, :3] @ F[:3], [0, 0, 0.3 * 9.81], atol=1e-12)
    np.testing.assert_allclose(F[3:], np.cross([0, 0, 0.01], F[:3]) + [0, 0, 0.02], atol=1e-12)
