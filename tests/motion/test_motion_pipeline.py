"""CoSAM2Pipeline.step on a hand-made sensed state: the joint commands' object-level
effect is the requested object twist; forces balance the requested wrench."""

import numpy as np
import pytest

from motion.compliance import ComplianceMotionController, section5_gain
from motion.coordinated import CoordinatedMotionGenerator
from motion.kinematics import DLSInverseKinematics, SerialChain, revolute_twist
from motion.object_motion import ScrewMotion
from motion.pipeline import CoSAM2Pipeline
from motion.surfaces import Plane, Sphere
from motion.types import FingerSensing, ForceResult, SensedState

RHO = 0.05
XI = np.array([0.01, -0.02, 0.03, 0.2, -0.1, 0.3])  # requested object body twist
MASS = 0.2


def rot(axis, angle):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def homogeneous(R, p):
    g = np.eye(4)
    g[:3, :3], g[:3, 3] = R, p
    return g


def hand_made_state(rng):
    """Ball at a rotated, offset pose; two flat fingertips tangent to it at slightly
    non-antipodal points, each touching at an offset (d1, d2) from the plate's origin."""
    g_po = homogeneous(rot([1, 2, 3], 0.7), [0.01, 0.02, 0.15])
    points = [RHO * np.array([0.1, -1.0, 0.15]), RHO * np.array([-0.05, 1.0, 0.1])]
    points = [RHO * p / np.linalg.norm(p) for p in points]
    fingers, chains = [], []
    for k, p in enumerate(points):
        z = -p / RHO  # plate normal, pointing into the ball
        x = np.cross(z, [0.3, 0.1, 1.0])
        x /= np.linalg.norm(x)
        R_of = np.column_stack([x, np.cross(z, x), z])
        d = np.array([0.004, -0.003 * k, 0.0])
        g_pf = g_po @ homogeneous(R_of, p - R_of @ d)
        twists = [revolute_twist(rng.normal(size=3), rng.normal(size=3) * 0.05) for _ in range(6)]
        chains.append(SerialChain(twists, g_pf))
        fingers.append((g_pf, p, z))
    return g_po, fingers, chains


class ConstantForces:
    """A stand-in Grasping Force Generator (the interface makes modules replaceable)."""

    def forces(self, contacts, wrench):
        return ForceResult(
            [np.zeros(4)] * len(contacts), [np.zeros(6)] * len(contacts), True, "fixed"
        )


def spatial(g, V):
    R, p = g[:3, :3], g[:3, 3]
    return np.concatenate([R @ V[:3] + np.cross(p, R @ V[3:]), R @ V[3:]])


def object_twist_implied(g_po, fingers, finger_twists):
    """Object spatial twist consistent with rolling contact (zero relative velocity of the
    material points at the contact, zero relative spin) with the given fingertip twists."""
    rows, rhs = [], []
    for (g_pf, p, z), V_f in zip(fingers, finger_twists):
        q = g_po[:3, :3] @ p + g_po[:3, 3]
        n = g_po[:3, :3] @ z
        Vs = spatial(g_pf, V_f)
        qhat = np.array([[0, -q[2], q[1]], [q[2], 0, -q[0]], [-q[1], q[0], 0]])
        rows.append(np.hstack([np.eye(3), -qhat]))  # v + ω × q
        rhs.append(Vs[:3] - qhat @ Vs[3:])
        rows.append(np.concatenate([np.zeros(3), n])[None])
        rhs.append([n @ Vs[3:]])
    A, b = np.vstack(rows), np.concatenate(rhs)
    sol, *_ = np.linalg.lstsq(A, b, rcond=None)
    return sol, np.linalg.norm(A @ sol - b)


def build(chains, forces, law="coordinated"):
    obj, tips = Sphere(RHO), [Plane(), Plane()]
    return CoSAM2Pipeline(
        obj,
        tips,
        ScrewMotion(XI, gain=1.0, mass=MASS),
        CoordinatedMotionGenerator(obj, tips, law=law, lam=0.5),
        forces,
        ComplianceMotionController(section5_gain()),
        DLSInverseKinematics(chains, damping=0.0),
    )


@pytest.mark.parametrize("law", ["coordinated", "individual"])
def test_step_realises_the_requested_object_twist(law):
    rng = np.random.default_rng(3)
    g_po, fingers, chains = hand_made_state(rng)
    pipe = build(chains, ConstantForces(), law)
    sensed = SensedState(
        time=0.0,
        g_po=g_po,
        fingers=[
            FingerSensing(theta=np.zeros(6), g_pf=g, contact_point=p, contact_normal=z)
            for g, p, z in fingers
        ],
    )
    # The second finger's Jacobian comes "from the simulator".
    sensed.fingers[1].jacobian = chains[1].body_jacobian(np.zeros(6))
    dt = 0.01
    cmd = pipe.step(sensed, dt)
    twists = [chains[i].body_jacobian(np.zeros(6)) @ cmd.fingers[i].theta_dot for i in range(2)]
    for i in range(2):
        np.testing.assert_allclose(cmd.fingers[i].theta, cmd.fingers[i].theta_dot * dt, atol=1e-15)
        np.testing.assert_allclose(twists[i], cmd.fingers[i].twist, atol=1e-10)
    V_s, residual = object_twist_implied(g_po, fingers, twists)
    assert residual < 1e-10
    np.testing.assert_allclose(V_s, spatial(g_po, XI), atol=1e-10)
    np.testing.assert_allclose(cmd.object_target.twist, XI, atol=1e-15)
    # Diagnostics: quality (8) of the sensed contacts; contact rates along its gradient.
    p1, p2 = fingers[0][1], fingers[1][1]
    assert abs(cmd.quality - np.sum((p2 - p1) ** 2)) < 1e-15
    np.testing.assert_allclose(cmd.contacts[0].alpha_f, [0.004, 0.0], atol=1e-14)
    np.testing.assert_allclose(cmd.contacts[1].alpha_f, [0.004, -0.003], atol=1e-14)


def test_step_with_the_force_solver_and_compliance():
    pytest.importorskip("grasp_forces")
    from motion.forces import GraspForceGenerator

    rng = np.random.default_rng(5)
    g_po, fingers, chains = hand_made_state(rng)
    obj, tips = Sphere(RHO), [Plane(), Plane()]
    forcegen = GraspForceGenerator(obj, tips, mu=0.8, model="sf", torsional_mu=0.005, method="socp")
    pipe = build(chains, forcegen)
    measured = np.zeros(6)
    sensed = SensedState(
        0.0,
        g_po,
        [
            FingerSensing(np.zeros(6), g, contact_point=p, contact_normal=z, wrench=measured)
            for g, p, z in fingers
        ],
    )
    cmd = pipe.step(sensed, 0.01)
    assert cmd.forces.success, cmd.forces.message
    # The fingertip forces (applied to the ball, in F_i) balance the weight: Σ R_pf f_i = m g e_z.
    total = sum(g[:3, :3] @ F[:3] for (g, _, _), F in zip(fingers, cmd.forces.fingertip_wrenches))
    np.testing.assert_allclose(total, [0, 0, MASS * 9.81], atol=1e-6)
    # Each pushes along its plate normal +z_F, inside the friction cone.
    for F in cmd.forces.fingertip_wrenches:
        assert F[2] > 0 and np.hypot(F[0], F[1]) <= 0.8 * F[2] + 1e-9
    # Eq. (22) with K_c[2][2] = 0.02 and a zero measured wrench: the fingertip also advances
    # along its normal by 0.02 · F^d_z.
    for F, V_d, f in zip(cmd.forces.fingertip_wrenches, cmd.motion.fingertip_twists, cmd.fingers):
        np.testing.assert_allclose(f.twist - V_d, [0, 0, 0.02 * F[2], 0, 0, 0], atol=1e-12)
    # The next tick warm-starts from this solution.
    assert forcegen.previous is not None and forcegen.previous.success
    assert pipe.step(sensed, 0.01).forces.success


def test_bad_input_is_rejected_by_name():
    rng = np.random.default_rng(1)
    g_po, fingers, chains = hand_made_state(rng)
    with pytest.raises(ValueError, match="g_po"):
        SensedState(0.0, np.ones((4, 4)), [])
    with pytest.raises(ValueError, match="eta or both contact_point"):
        FingerSensing(np.zeros(6), fingers[0][0])
    pipe = build(chains, ConstantForces())
    sensed = SensedState(
        0.0,
        g_po,
        [
            FingerSensing(
                np.zeros(6),
                fingers[0][0],
                contact_point=fingers[0][1],
                contact_normal=fingers[0][2],
            )
        ],
    )
    with pytest.raises(ValueError, match="fingers"):
        pipe.step(sensed, 0.01)
    with pytest.raises(ValueError, match="coordinator"):
        CoSAM2Pipeline(
            Sphere(RHO),
            [Plane()],
            ScrewMotion(XI),
            object(),
            ConstantForces(),
            ComplianceMotionController(np.zeros((6, 6))),
            DLSInverseKinematics(chains),
        )


def test_profiled_step_times_exactly_the_pipeline_modules():
    pytest.importorskip("grasp_forces")
    from motion.forces import GraspForceGenerator
    from motion.pipeline import MODULES
    from motion.types import StepTimings

    rng = np.random.default_rng(5)
    g_po, fingers, chains = hand_made_state(rng)
    obj, tips = Sphere(RHO), [Plane(), Plane()]
    pipe = build(
        chains,
        GraspForceGenerator(obj, tips, mu=0.8, model="sf", torsional_mu=0.005, method="socp"),
    )
    sensed = SensedState(
        0.0,
        g_po,
        [
            FingerSensing(np.zeros(6), g, contact_point=p, contact_normal=z, wrench=np.zeros(6))
            for g, p, z in fingers
        ],
    )
    off = pipe.step(sensed, 0.01)
    assert off.timings is None  # profiling is off by default
    pipe.profile = True
    on = pipe.step(sensed, 0.01)
    t = on.timings
    assert isinstance(t, StepTimings)
    assert (
        list(t.modules)
        == list(MODULES)
        == ["object_motion", "coordinator", "force_generator", "compliance", "ik"]
    )
    assert all(
        getattr(pipe, name) is not None for name in MODULES
    )  # they are the pipeline's attributes
    assert all(v >= 0.0 for v in t.modules.values()) and t.step > 0.0
    assert sum(t.modules.values()) <= t.step and t.rest >= 0.0
    # The force generator reports its solver call, a part of its own time.
    assert 0.0 <= on.forces.solve_time <= t.modules["force_generator"]
    # Profiling does not change what the (stateless) modules return.
    for a, b in zip(off.motion.fingertip_twists, on.motion.fingertip_twists):
        np.testing.assert_array_equal(a, b)
    assert (
        CoSAM2Pipeline(
            pipe.object_surface,
            pipe.fingertip_surfaces,
            pipe.object_motion,
            pipe.coordinator,
            pipe.force_generator,
            pipe.compliance,
            pipe.ik,
            profile=True,
        )
        .step(sensed, 0.01)
        .timings
    )


def test_motion_rates_realise_the_desired_fingertip_motion_alone():
    """CoSAM2Pipeline(motion_rates=True): each finger's motion_rate realises V^d (without
    eq. 22's force correction, which the commanded twist has); the joint commands are
    those of the pipeline without it."""
    pytest.importorskip("grasp_forces")
    from motion.forces import GraspForceGenerator

    rng = np.random.default_rng(5)
    g_po, fingers, chains = hand_made_state(rng)
    obj, tips = Sphere(RHO), [Plane(), Plane()]
    sensed = SensedState(
        0.0,
        g_po,
        [
            FingerSensing(np.zeros(6), g, contact_point=p, contact_normal=z, wrench=np.zeros(6))
            for g, p, z in fingers
        ],
    )
    commands = []
    for motion_rates in (False, True):
        forcegen = GraspForceGenerator(obj, tips, mu=0.8, model="sf", torsional_mu=0.005)
        pipe = build(chains, forcegen)
        pipe.motion_rates = motion_rates
        commands.append(pipe.step(sensed, 0.01))
    plain, fed = commands
    for i, (a, b) in enumerate(zip(plain.fingers, fed.fingers)):
        assert a.motion_rate is None
        np.testing.assert_array_equal(a.theta_dot, b.theta_dot)
        J = chains[i].body_jacobian(np.zeros(6))
        V_d = fed.motion.fingertip_twists[i]
        np.testing.assert_allclose(J @ b.motion_rate, V_d, atol=1e-10)
        assert np.linalg.norm(b.twist - V_d) > 1e-4  # the force correction is not in it
