"""The coordinated law on fingers with fewer than 6 joints (docs/motion.md, "Fingers with
fewer than 6 joints"): kinematic 4-joint PoE fingers on a ball.

References independent of the implementation: the relative contact velocity from the 4×4
frames (``contact_velocity``), Montana's α̇_o (``montana``), the range of J by its
pseudo-inverse, the least-rolling motion from the KKT system of the equality-constrained
least squares, the steerable subspace from scipy's null space, and for a soft finger's
spin task the damped spin's Newton step from central differences along that null space
and the moment about the contact normal from the MLS adjoint.
"""

import warnings

import numpy as np
import pytest
from scipy.linalg import null_space, orth

from motion.compliance import (
    ComplianceMotionController,
    section5_gain,
    spin_joint_twist,
    spin_twist,
    torsional_twist,
)
from motion.contact_kinematics import (
    contact_from_tactile,
    contact_velocity,
    finger_to_object_contact,
    montana,
    object_contact_frame,
    rolling_rate_rows,
    wrench_basis,
)
from motion.coordinated import (
    LIMIT_HORIZON,
    LIMIT_MARGIN,
    SPIN_DAMPING,
    CoordinatedMotionGenerator,
    joint_space_law,
    spin_prioritised,
)
from motion.forces import GraspForceGenerator
from motion.kinematics import DLSInverseKinematics, SerialChain, revolute_twist
from motion.object_motion import ScrewMotion
from motion.pipeline import CoSAM2Pipeline
from motion.quality import CallableQuality, GraspMapQuality
from motion.rigid import adjoint, inverse, pose
from motion.rolling_sim import make_scenario
from motion.surfaces import Plane, Sphere
from motion.types import ContactCoordinates, FingerSensing, SensedState

RHO = 0.05
TIP = 0.012
DIRECTIONS = {
    2: [[0.2, -1.0, 0.3], [-0.1, 1.0, -0.2]],
    3: [[0.1, -1.0, 0.35], [-0.8, 0.6, 0.1], [0.8, 0.7, -0.2]],
}


def frame_facing(z, hint=(0.3, 0.1, 1.0)):
    z = np.asarray(z, float) / np.linalg.norm(z)
    x = np.cross(z, hint)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def four_joint_hand(k, tip, rng, joints=4):
    """Fingers of ``joints`` revolute joints (an abduction axis, then parallel flexion axes
    behind the tip) touching a ball of radius RHO at the centre of O = P; contacts from the
    geometry (contact_from_tactile)."""
    obj = Sphere(RHO)
    tips, chains, contacts = [], [], []
    for d in DIRECTIONS[k]:
        d = np.asarray(d) / np.linalg.norm(d)
        point = RHO * d
        surface = Plane() if tip == "plane" else Sphere(TIP)
        R = frame_facing(-d)  # a pad's z_F into the ball
        if tip != "plane":
            R = R[:, [2, 0, 1]]  # a tip sphere touches on its chart's equator (x_F)
        # Plane: F on the pad, the contact 3 mm off its origin; sphere: F at the tip centre.
        origin = point - R @ [0.003, -0.002, 0.0] if tip == "plane" else point + TIP * d
        g_pf = pose(R, origin)
        flex = np.cross(d, rng.normal(size=3))
        flex /= np.linalg.norm(flex)
        along = np.cross(flex, d)
        axes = [d + 0.3 * rng.normal(size=3)] + [
            flex + 0.05 * rng.normal(size=3) for _ in range(joints - 1)
        ]
        points = [origin + 0.09 * d] + [
            origin + 0.02 * j * d + 0.01 * along for j in range(joints - 1, 0, -1)
        ]
        chains.append(SerialChain([revolute_twist(w, q) for w, q in zip(axes, points)], g_pf))
        tips.append(surface)
        contacts.append(contact_from_tactile(obj, surface, point, -d, g_pf))
    return obj, tips, chains, contacts


def object_twist(rng):
    return rng.normal(size=6) * [0.02, 0.02, 0.02, 0.4, 0.4, 0.4]


def metric_rate(obj, alpha_o, a_dot, grad):
    """⟨M∇f, M α̇⟩ = ∇f·MᵀM α̇, the contact's share of df/dt (eq. 10)."""
    M = obj.metric(alpha_o)
    return float(grad @ (M.T @ M) @ a_dot)


def finger_problem(obj, fin, eta, V_po, J, model):
    """(L, a, B, N) of the joint-space law from the checked public frames (MLS adjoints)."""
    a = adjoint(inverse(object_contact_frame(obj, eta))) @ V_po
    L = adjoint(inverse(finger_to_object_contact(fin, eta))) @ J
    N = rolling_rate_rows(obj.local(eta.alpha_o), fin.local(eta.alpha_f), eta.psi)
    return L, a, wrench_basis(model), N


@pytest.mark.parametrize("k", [2, 3])
@pytest.mark.parametrize("tip", ["plane", "sphere"])
def test_four_joint_coordinated_law_keeps_contacts_and_rises_at_least_as_fast(k, tip):
    rng = np.random.default_rng(11 + k)
    obj, tips, chains, contacts = four_joint_hand(k, tip, rng)
    lam = 0.7
    coord = CoordinatedMotionGenerator(obj, tips, law="coordinated", lam=lam, model="pcwf")
    least = CoordinatedMotionGenerator(
        obj, tips, law="individual", model="pcwf", resolution="rolling"
    )
    alphas = [c.alpha_o for c in contacts]
    numeric = CallableQuality(obj, coord.quality.value)
    for _ in range(3):
        theta = rng.uniform(-0.3, 0.3, size=(k, 4))
        jac = [c.body_jacobian(t) for c, t in zip(chains, theta)]
        V_po = object_twist(rng)
        out, ref = (
            coord.fingertip_twists(V_po, contacts, jac),
            least.fingertip_twists(V_po, contacts, jac),
        )
        grads = coord.quality.gradient(alphas)
        partials = numeric.partials(alphas)
        assert out.rolling_freedom == [1] * k  # 3 pcwf rows on 4 joints: one direction left
        rate_coord = rate_least = 0.0
        for i, (fin, eta, J) in enumerate(zip(tips, contacts, jac)):
            V, V_ref = out.fingertip_twists[i], ref.fingertip_twists[i]
            for twist in (V, V_ref):
                np.testing.assert_allclose(
                    J @ np.linalg.pinv(J) @ twist, twist, atol=1e-12
                )  # joints realise it
                rel = contact_velocity(obj, fin, eta, V_po, twist)
                assert np.linalg.norm(rel[:3]) < 1e-9 * np.linalg.norm(V_po)  # no slip
            rel = contact_velocity(obj, fin, eta, V_po, V)
            np.testing.assert_allclose(
                out.alpha_o_dot[i], montana(obj, fin, eta, rel)[1], atol=1e-10
            )
            # The least-rolling motion: KKT of min ‖N(Lθ̇ − a)‖ s.t. Bᵀ(Lθ̇ − a) = 0.
            L, a, B, N = finger_problem(obj, fin, eta, V_po, J, "pcwf")
            P, q, E, e = N @ L, N @ a, B.T @ L, B.T @ a
            kkt = np.block([[2 * P.T @ P, E.T], [E, np.zeros((3, 3))]])
            x = np.linalg.lstsq(kkt, np.concatenate([2 * P.T @ q, e]), rcond=None)[0][:4]
            M = obj.metric(eta.alpha_o)
            np.testing.assert_allclose(M @ ref.alpha_o_dot[i], P @ x - q, atol=1e-10)
            # df/dt gains exactly λ‖Π M∇f‖², Π onto the contact motions the joints can steer.
            steerable = orth(P @ null_space(E))  # the contact motions the joints can still choose
            proj = steerable @ (steerable.T @ (M @ grads[i]))
            gain = metric_rate(obj, eta.alpha_o, out.alpha_o_dot[i], grads[i]) - metric_rate(
                obj, eta.alpha_o, ref.alpha_o_dot[i], grads[i]
            )
            np.testing.assert_allclose(gain, lam * proj @ proj, rtol=1e-7, atol=1e-14)
            rate_coord += partials[i] @ out.alpha_o_dot[i]
            rate_least += partials[i] @ ref.alpha_o_dot[i]
        assert rate_coord >= rate_least - 1e-9 * abs(rate_least)


def test_six_joint_law_is_the_papers_on_the_section_5_hand():
    """The joint-space law on full-rank 6-joint fingers gives eqs. (5)–(7)'s fingertip
    twists (the generator's closed form, no Jacobians) to 1e-10, for sf and pcwf."""
    s = make_scenario("section-5", "coordinated")
    obj, tips, contacts = s.object_surface, s.fingertip_surfaces, s.contacts
    rng = np.random.default_rng(5)
    for model in ("sf", "pcwf"):
        cmg = CoordinatedMotionGenerator(obj, tips, lam=s.lam, model=model)
        for t in (0.0, 7.3):
            V_po = s.object_motion.target(t, np.eye(4)).twist + object_twist(rng)
            paper = cmg.fingertip_twists(V_po, contacts)
            grads = cmg.quality.gradient([c.alpha_o for c in contacts])
            for i, (fin, eta) in enumerate(zip(tips, contacts)):
                J = rng.normal(size=(6, 6)) + 3.0 * np.eye(6)  # full rank
                L, a, B, N = finger_problem(obj, fin, eta, V_po, J, model)
                target = obj.metric(eta.alpha_o) @ (s.lam * grads[i])
                theta_dot, steer, met = joint_space_law(L, a, B, N, target)
                assert steer == 2 and met
                np.testing.assert_allclose(J @ theta_dot, paper.fingertip_twists[i], atol=1e-10)


def test_soft_fingers_on_four_joints_follow_the_individual_law_and_say_so():
    rng = np.random.default_rng(2)
    obj, tips, chains, contacts = four_joint_hand(3, "sphere", rng)
    jac = [c.body_jacobian(np.zeros(4)) for c in chains]
    V_po = object_twist(rng)
    coord = CoordinatedMotionGenerator(obj, tips, lam=0.5, model="sf")
    with pytest.warns(RuntimeWarning, match="no rolling freedom.*model='pcwf'"):
        out = coord.fingertip_twists(V_po, contacts, jac)
    assert out.rolling_freedom == [0, 0, 0]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # said once per finger, not every tick
        coord.fingertip_twists(V_po, contacts, jac)
    # 4 sf rows on 4 joints fix the joint rates: the individual law's minimum-norm joint rates.
    individual = CoordinatedMotionGenerator(
        obj, tips, law="individual", model="sf", resolution="joint"
    )
    for V, V_ind in zip(
        out.fingertip_twists, individual.fingertip_twists(V_po, contacts, jac).fingertip_twists
    ):
        np.testing.assert_allclose(V, V_ind, atol=1e-10)


def test_refused_only_where_the_contact_constraints_cannot_be_met():
    rng = np.random.default_rng(4)
    obj, tips, chains, contacts = four_joint_hand(3, "sphere", rng, joints=3)
    jac = [c.body_jacobian(np.zeros(3)) for c in chains]
    V_po = object_twist(rng)
    with pytest.raises(
        ValueError, match=r"finger 0: its 3 joints cannot meet the 4 'sf' contact constraints"
    ):
        CoordinatedMotionGenerator(obj, tips, model="sf").fingertip_twists(V_po, contacts, jac)
    # Point contacts: 3 rows on 3 joints can be met; no rolling freedom left.
    with pytest.warns(RuntimeWarning):
        out = CoordinatedMotionGenerator(obj, tips, model="pcwf").fingertip_twists(
            V_po, contacts, jac
        )
    for fin, eta, V in zip(tips, contacts, out.fingertip_twists):
        assert np.linalg.norm(contact_velocity(obj, fin, eta, V_po, V)[:3]) < 1e-9 * np.linalg.norm(
            V_po
        )


@pytest.mark.parametrize("model", ["pcwf", "sf"])
def test_contact_constraints_hold_in_the_joint_commands_after_compliance_and_ik(model):
    """Pipeline tick on 4-joint flat-pad fingers with a force error: the joint rates sent
    keep the contacts rolling without slip, and move along the normal exactly as eq. (22)'s
    correction asks; plain damped least squares of the same twists would not."""
    rng = np.random.default_rng(8)
    obj, tips, chains, contacts = four_joint_hand(
        3, "plane", rng
    )  # 3 point contacts: force closure
    k_n = 0.02
    ik = DLSInverseKinematics(chains, damping=1e-2)
    lam = 0.5 if model == "pcwf" else 0.0  # sf: no rolling freedom on 4 joints
    pipe = CoSAM2Pipeline(
        obj,
        tips,
        ScrewMotion(object_twist(rng), gain=1.0, mass=0.1),
        CoordinatedMotionGenerator(obj, tips, lam=lam, model=model),
        GraspForceGenerator(
            obj, tips, mu=0.8, model=model, torsional_mu=0.005 if model == "sf" else None
        ),
        ComplianceMotionController(section5_gain(k_n)),
        ik,
    )
    theta = np.zeros(4)
    fingers = [
        FingerSensing(theta, c.forward(theta), eta=eta, wrench=rng.normal(size=6))
        for c, eta in zip(chains, contacts)
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        cmd = pipe.step(SensedState(0.0, np.eye(4), fingers), dt=0.002)
    assert cmd.forces.success
    V_po = cmd.object_target.twist
    slip = []
    for i, (fin, eta, chain, f) in enumerate(zip(tips, contacts, chains, fingers)):
        J = chain.body_jacobian(theta)
        correction = k_n * (
            cmd.forces.fingertip_wrenches[i][2] - f.wrench[2]
        )  # along z_F = the normal
        rel = contact_velocity(obj, fin, eta, V_po, J @ cmd.fingers[i].theta_dot)
        np.testing.assert_allclose(
            rel[:3], [0.0, 0.0, correction], atol=1e-9 * np.linalg.norm(V_po)
        )
        if model == "sf":
            assert abs(rel[5]) < 1e-9 * np.linalg.norm(V_po)
        plain = ik.joint_step(i, theta, cmd.fingers[i].twist, J, 0.002)[1]
        slip.append(np.linalg.norm(contact_velocity(obj, fin, eta, V_po, J @ plain)[:2]))
        assert abs(correction) > 1e-4
    assert max(slip) > 1e-6  # what the contact rows first prevent


@pytest.mark.filterwarnings("ignore:.*no rolling freedom")
def test_a_singular_configuration_degrades_to_least_squares_and_says_so():
    """A 4-joint finger whose Jacobian has lost rank (two joints in line) cannot meet its 3
    pcwf rows for a general object motion: the tick goes on with the least-squares slip."""
    rng = np.random.default_rng(6)
    obj, tips, chains, contacts = four_joint_hand(3, "sphere", rng)
    jac = [c.body_jacobian(np.zeros(4)) for c in chains]
    J = jac[1].copy()
    J[:, 2], J[:, 3] = J[:, 0], J[:, 0] + J[:, 1]  # rank 2
    jac[1] = J
    V_po = object_twist(rng)
    coord = CoordinatedMotionGenerator(obj, tips, lam=0.5, model="pcwf")
    with pytest.warns(RuntimeWarning, match="finger 1: its contact constraints cannot be met"):
        out = coord.fingertip_twists(V_po, contacts, jac)
    L, a, B, _ = finger_problem(obj, tips[1], contacts[1], V_po, J, "pcwf")
    best = np.linalg.lstsq(B.T @ L, B.T @ a, rcond=None)[0]  # the least slip the joints allow
    slip = contact_velocity(obj, tips[1], contacts[1], V_po, out.fingertip_twists[1])[:3]
    least = contact_velocity(obj, tips[1], contacts[1], V_po, J @ best)[:3]
    assert np.linalg.norm(least) > 1e-4 * np.linalg.norm(V_po)  # truly unmeetable
    np.testing.assert_allclose(np.linalg.norm(slip), np.linalg.norm(least), rtol=1e-8)
    for i in (0, 2):  # the other fingers are unaffected
        assert np.linalg.norm(
            contact_velocity(obj, tips[i], contacts[i], V_po, out.fingertip_twists[i])[:3]
        ) < 1e-9 * np.linalg.norm(V_po)


def test_steering_bound_keeps_contacts_and_a_non_negative_gain():
    """The trust region on the steering joint rates (docs/motion.md, "The steering bound"):
    where inactive the law is the unbounded one; where active the steering joint rates
    (against the least-rolling law's, both from the joint rates that realise the twists)
    have exactly the bound's norm, the contacts still roll without slip, and the quality
    gain over the least-rolling law is s ≥ 0 times the unbounded gain, s = bound/‖steer‖."""
    rng = np.random.default_rng(21)
    obj, tips, chains, contacts = four_joint_hand(3, "sphere", rng)
    lam = 0.7
    theta = rng.uniform(-0.3, 0.3, size=(3, 4))
    jac = [c.body_jacobian(t) for c, t in zip(chains, theta)]
    V_po = object_twist(rng)
    alphas = [c.alpha_o for c in contacts]
    partials = CallableQuality(
        obj, CoordinatedMotionGenerator(obj, tips, model="pcwf").quality.value
    ).partials(alphas)

    def run(**kw):
        out = CoordinatedMotionGenerator(obj, tips, lam=lam, model="pcwf", **kw).fingertip_twists(
            V_po, contacts, jac
        )
        return [np.linalg.pinv(J) @ V for J, V in zip(jac, out.fingertip_twists)], out.alpha_o_dot

    least, least_rates = run(law="individual", resolution="rolling")
    free, free_rates = run()
    steer = [np.linalg.norm(t - t0) for t, t0 in zip(free, least)]
    assert min(steer) > 0.0
    loose, _ = run(max_steer=2.0 * max(steer))
    for t, t_free in zip(loose, free):
        np.testing.assert_allclose(t, t_free, atol=1e-12)
    bound = 0.5 * min(steer)
    tight, tight_rates = run(max_steer=bound)
    for i, (fin, eta, J) in enumerate(zip(tips, contacts, jac)):
        assert np.linalg.norm(tight[i] - least[i]) == pytest.approx(bound, rel=1e-9)
        rel = contact_velocity(obj, fin, eta, V_po, J @ tight[i])
        assert np.linalg.norm(rel[:3]) < 1e-9 * np.linalg.norm(V_po)
        s = bound / steer[i]
        gain_free = partials[i] @ (free_rates[i] - least_rates[i])
        gain_tight = partials[i] @ (tight_rates[i] - least_rates[i])
        assert gain_free >= -1e-12
        np.testing.assert_allclose(gain_tight, s * gain_free, rtol=1e-6, atol=1e-14)


def test_steering_stops_short_of_the_joint_limits():
    """The joint-limit damper on the steering: with the limits far away the law is the
    bounded one; with finger 0's most-steered joint a little beyond the margin from the limit
    it is steered towards, that joint's steering rate is exactly (room − margin)/horizon,
    no joint exceeds its own allowance, the contacts still roll without slip and the quality
    gain over the least-rolling law is the same fraction s ≥ 0 of the undamped one; inside
    the margin finger 0 follows the least-rolling law."""
    rng = np.random.default_rng(21)
    obj, tips, chains, contacts = four_joint_hand(3, "sphere", rng)
    theta = rng.uniform(-0.3, 0.3, size=(3, 4))
    jac = [c.body_jacobian(t) for c, t in zip(chains, theta)]
    V_po = object_twist(rng)
    partials = CallableQuality(
        obj, CoordinatedMotionGenerator(obj, tips, model="pcwf").quality.value
    ).partials([c.alpha_o for c in contacts])

    def run(limits, **kw):
        cmg = CoordinatedMotionGenerator(
            obj, tips, lam=0.7, model="pcwf", joint_limits=limits, **kw
        )
        cmg.joint_positions = list(theta)
        out = cmg.fingertip_twists(V_po, contacts, jac)
        return [np.linalg.pinv(J) @ V for J, V in zip(jac, out.fingertip_twists)], out.alpha_o_dot

    far = [(t - 1e6, t + 1e6) for t in theta]
    least, least_rates = run(far, law="individual", resolution="rolling")
    free, free_rates = run(far, max_steer=1e3)
    free_no_limits, _ = run(None, max_steer=1e3)
    for t, t_free in zip(free, free_no_limits):
        np.testing.assert_allclose(t, t_free, atol=1e-12)
    steer = free[0] - least[0]
    j = int(np.argmax(np.abs(steer)))
    room = LIMIT_MARGIN + 0.5 * LIMIT_HORIZON * abs(steer[j])  # allows half its rate
    lower, upper = far[0][0].copy(), far[0][1].copy()
    if steer[j] > 0:
        upper[j] = theta[0][j] + room
    else:
        lower[j] = theta[0][j] - room
    damped, damped_rates = run([(lower, upper), *far[1:]], max_steer=1e3)
    damped_steer = damped[0] - least[0]
    assert abs(damped_steer[j]) == pytest.approx(0.5 * abs(steer[j]), rel=1e-9)
    np.testing.assert_allclose(damped_steer, 0.5 * steer, rtol=1e-9, atol=1e-12)
    for i in (1, 2):
        np.testing.assert_allclose(damped[i], free[i], atol=1e-12)
    rel = contact_velocity(obj, tips[0], contacts[0], V_po, jac[0] @ damped[0])
    assert np.linalg.norm(rel[:3]) < 1e-9 * np.linalg.norm(V_po)
    gain_free = partials[0] @ (free_rates[0] - least_rates[0])
    gain_damped = partials[0] @ (damped_rates[0] - least_rates[0])
    assert gain_free > 0.0
    np.testing.assert_allclose(gain_damped, 0.5 * gain_free, rtol=1e-6)
    if steer[j] > 0:
        upper[j] = theta[0][j] + 0.5 * LIMIT_MARGIN
    else:
        lower[j] = theta[0][j] - 0.5 * LIMIT_MARGIN
    stopped, _ = run([(lower, upper), *far[1:]], max_steer=1e3)
    np.testing.assert_allclose(stopped[0], least[0], atol=1e-12)


@pytest.mark.parametrize("scale", [0.025, 3.0])
def test_lambda_is_a_rate_at_any_object_size(scale):
    """σ_min of the moment-scaled grasp map is dimensionless, so its plain metric gradient
    grows as 1/ρ²; with ``length`` = the ball's radius the contact rates α̇_o (rad/s) on
    a ball of radius ρ are those on the unit ball, at the same λ (docs/motion.md, "Units
    of λ∇f").  Without it they are 1/ρ² times larger."""
    alphas = [(0.1, 0.2), (-0.3, 2.1), (0.2, 4.0)]

    def rates(rho, length):
        obj, tips = Sphere(rho), [Sphere(0.3 * rho) for _ in alphas]
        quality = GraspMapQuality(obj, model="pcwf", length=rho)
        contacts = [
            ContactCoordinates(alpha_f=np.zeros(2), alpha_o=np.array(a), psi=0.4) for a in alphas
        ]
        cmg = CoordinatedMotionGenerator(
            obj, tips, quality=quality, lam=0.1, model="pcwf", length=length
        )
        return np.array(cmg.fingertip_twists(np.zeros(6), contacts).alpha_o_dot)

    unit = rates(1.0, 1.0)
    assert np.linalg.norm(unit) > 1e-3
    np.testing.assert_allclose(rates(scale, scale), unit, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(rates(scale, 1.0), unit / scale**2, rtol=1e-9, atol=1e-12)


def spin_reference(obj, fin, eta, V_po, J, damping):
    """θ̇ of the individual law with a soft finger's spin task, built independently: the
    minimum-norm joint rates of the pcwf contact rows (pinv), scipy's null space z of those
    rows, and the scalar s minimising the quadratic (spin residual)² + damping² s², its
    Newton step from central differences (exact on a quadratic)."""
    L, a, B, _ = finger_problem(obj, fin, eta, V_po, J, "pcwf")
    E, e = B.T @ L, B.T @ a
    rates = np.linalg.pinv(E) @ e
    (z,) = null_space(E).T  # 3 rows on 4 joints: one direction left
    spin = L[5] @ rates - a[5]  # ω_z of the relative twist in L_o

    def cost(s):
        return (spin + s * (L[5] @ z)) ** 2 + (damping * s) ** 2

    slope, curvature = (cost(1.0) - cost(-1.0)) / 2.0, cost(1.0) - 2.0 * cost(0.0) + cost(-1.0)
    return rates - (slope / curvature) * z


@pytest.mark.parametrize("compiled", [True, False])
def test_spin_task_is_the_damped_least_squares_of_the_relative_spin(compiled):
    """Individual law, joint resolution, spin task on 4-joint fingers with round tips: the
    fingertip twists equal the independent construction of :func:`spin_reference`; the
    contacts still roll without slip, and the relative spin is below the least-norm law's."""
    rng = np.random.default_rng(21)
    obj, tips, chains, contacts = four_joint_hand(2, "sphere", rng)
    spin = CoordinatedMotionGenerator(
        obj,
        tips,
        law="individual",
        model="pcwf",
        resolution="joint",
        spin_task=True,
        compiled=compiled,
    )
    plain = CoordinatedMotionGenerator(
        obj, tips, law="individual", model="pcwf", resolution="joint"
    )
    for _ in range(4):
        jac = [c.body_jacobian(rng.uniform(-0.4, 0.4, size=4)) for c in chains]
        V_po = object_twist(rng)
        out = spin.fingertip_twists(V_po, contacts, jac)
        ref = plain.fingertip_twists(V_po, contacts, jac)
        for fin, eta, J, V, V_plain in zip(
            tips, contacts, jac, out.fingertip_twists, ref.fingertip_twists
        ):
            expected = J @ spin_reference(obj, fin, eta, V_po, J, SPIN_DAMPING)
            np.testing.assert_allclose(V, expected, atol=1e-9 * np.linalg.norm(expected))
            rel = contact_velocity(obj, fin, eta, V_po, V)
            assert np.linalg.norm(rel[:3]) < 1e-9 * np.linalg.norm(V_po)
            assert abs(rel[5]) < abs(contact_velocity(obj, fin, eta, V_po, V_plain)[5])
        assert out.contact_rows is not None and out.contact_rows[0].shape == (3, 6)


def test_undamped_spin_task_on_five_joints_is_the_minimum_norm_of_the_soft_finger_rows():
    """With no damping and a joint to spare, the spin task meets the spin exactly: the joint
    rates are the minimum-norm solution of the four sf rows (pinv), and the coordinated
    law's steering then moves only in what the contact rows and the spin leave free."""
    rng = np.random.default_rng(23)
    obj, tips, chains, contacts = four_joint_hand(2, "sphere", rng, joints=5)
    for fin, eta, chain in zip(tips, contacts, chains):
        J = chain.body_jacobian(rng.uniform(-0.3, 0.3, size=5))
        V_po = object_twist(rng)
        L, a, B, N = finger_problem(obj, fin, eta, V_po, J, "pcwf")
        E, e = B.T @ L, B.T @ a
        S, s = wrench_basis("sf").T @ L, wrench_basis("sf").T @ a
        theta_dot, _ = spin_prioritised(E, e, L, a, True, [], damping=0.0)
        np.testing.assert_allclose(theta_dot, np.linalg.pinv(S) @ s, atol=1e-10)
        # The coordinated law with the (damped) spin task: one rolling direction steered,
        # and the steering changes neither the contact rows nor the spin.
        target = rng.normal(size=2) * 0.01
        steered, freedom, met = joint_space_law(L, a, B, N, target, spin=True)
        least, _, _ = joint_space_law(L, a, B, N, np.zeros(2), spin=True)
        assert freedom == 1 and met
        step = steered - least
        assert np.linalg.norm(step) > 1e-6
        np.testing.assert_allclose(E @ step, 0.0, atol=1e-12)
        np.testing.assert_allclose(L[5] @ step, 0.0, atol=1e-12)


def test_spin_task_fades_where_the_joints_lose_the_spin():
    """A free direction that barely spins the fingertip (spin ε per unit joint speed): the
    damped task's extra joint speed stays below |residual|/(2 damping) (the largest σ/(σ² +
    μ²)) at any ε, where the undamped task's grows as 1/ε."""
    rng = np.random.default_rng(25)
    E = rng.normal(size=(3, 4))
    e = rng.normal(size=3)
    (z,) = null_space(E).T
    base = np.linalg.pinv(E) @ e
    for eps in (1e-1, 1e-3, 1e-6):
        L = rng.normal(size=(6, 4))
        L[5] = rng.normal(size=3) @ E + eps * z  # the spin row: ε along the free direction
        a = rng.normal(size=6)
        residual = abs(L[5] @ base - a[5])
        theta_dot, _ = spin_prioritised(E, e, L, a, True, [])
        assert np.linalg.norm(theta_dot - base) <= residual / (2 * SPIN_DAMPING) * (1 + 1e-9)
        undamped, _ = spin_prioritised(E, e, L, a, True, [], damping=0.0)
        np.testing.assert_allclose(np.linalg.norm(undamped - base), residual / eps, rtol=1e-6)


def test_spin_task_needs_point_contacts_in_the_law():
    obj, tips, _, _ = four_joint_hand(2, "sphere", np.random.default_rng(0))
    with pytest.raises(ValueError, match="spin_task needs model='pcwf'"):
        CoordinatedMotionGenerator(obj, tips, model="sf", spin_task=True)


def test_coordinated_law_with_the_spin_task_on_four_joints_says_it_cannot_steer():
    rng = np.random.default_rng(27)
    obj, tips, chains, contacts = four_joint_hand(2, "sphere", rng)
    jac = [c.body_jacobian(np.zeros(4)) for c in chains]
    coord = CoordinatedMotionGenerator(obj, tips, lam=0.5, model="pcwf", spin_task=True)
    with pytest.warns(RuntimeWarning, match="the spin task takes the last freedom"):
        out = coord.fingertip_twists(object_twist(rng), contacts, jac)
    assert out.rolling_freedom == [0, 0]


def test_torsional_compliance_is_eq_22_on_the_spin_moment():
    """ξ = spin_twist(p, n) measures a wrench's moment about the contact normal line (the
    wrench moved to the contact point by the MLS adjoint); ζ = spin_joint_twist is the
    damped least-squares fit of ξ by the joint motions that keep the contact point still
    (scipy's null space and numpy's lstsq on the stacked damped system); the correction
    k ζ ξᵀ(F^d − F^m) turns the fingertip about the contact normal, towards +n where the
    spin moment is below the desired one; the controller adds it to eq. (22)."""
    rng = np.random.default_rng(29)
    _, tips, chains, contacts = four_joint_hand(2, "sphere", rng)
    k_t, K = 40.0, section5_gain(0.02)
    J = chains[0].body_jacobian(rng.uniform(-0.3, 0.3, size=4))
    geo = tips[0].local(contacts[0].alpha_f)
    p, n = geo.point, geo.frame[:, 2]  # the contact in F_0, n = z_c (z of L_f)
    xi = spin_twist(p, n)
    V, F_d, F_m = rng.normal(size=(3, 6))
    for F in (F_d, F_m):
        at_contact = adjoint(pose(np.eye(3), p)).T @ F
        assert xi @ F == pytest.approx(n @ at_contact[3:], rel=1e-12)
    # ζ: the damped fit of ξ within the motions that keep the contact point still.
    still = null_space(np.hstack([np.eye(3), -adjoint(pose(np.eye(3), p))[:3, 3:]]) @ J)
    JZ = J @ still
    stacked = np.vstack([JZ, SPIN_DAMPING * np.eye(still.shape[1])])
    y = np.linalg.lstsq(stacked, np.concatenate([xi, np.zeros(still.shape[1])]), rcond=None)[0]
    zeta = spin_joint_twist(J, p, n)
    np.testing.assert_allclose(zeta, JZ @ y, atol=1e-12)
    np.testing.assert_allclose(zeta[:3] + np.cross(zeta[3:], p), 0.0, atol=1e-12)
    assert zeta[3:] @ n > 0.0  # the spin about +n, as far as these joints make it
    error = xi @ (F_d - F_m)
    np.testing.assert_allclose(
        torsional_twist(xi, zeta, k_t, F_d, F_m), k_t * error * zeta, rtol=1e-12
    )
    plain = ComplianceMotionController(K)
    soft = ComplianceMotionController(K, torsional=k_t)
    np.testing.assert_array_equal(
        soft.twists([V, V], [F_d, F_d], [F_m, F_m])[0], plain.twists([V], [F_d], [F_m])[0]
    )
    soft.spin_axes = [(xi, zeta), None]
    out = soft.twists([V, V], [F_d, F_d], [F_m, F_m])
    general = ComplianceMotionController(K)
    want = general.twists([V, V], [F_d, F_d], [F_m, F_m])
    np.testing.assert_allclose(out[0], want[0] + k_t * error * zeta, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(out[1], want[1])
    with pytest.raises(ValueError, match="spin_axes has 2 entries for 1 fingers"):
        soft.twists([V], [F_d], [F_m])
    with pytest.raises(ValueError, match="torsional"):
        ComplianceMotionController(K, torsional=-1.0)


def test_the_fit_of_the_spin_fades_where_the_joints_cannot_make_it():
    """A finger whose contact-preserving motions make almost no rotation (scaled by ε): ζ
    costs at most 1/(2 damping) of joint speed, and vanishes with ε."""
    rng = np.random.default_rng(31)
    p, n = np.array([0.0, 0.0, 0.012]), np.array([0.0, 0.0, 1.0])
    J = rng.normal(size=(6, 4))
    still = null_space(np.hstack([np.eye(3), -adjoint(pose(np.eye(3), p))[:3, 3:]]) @ J)
    for eps in (1e-1, 1e-3, 1e-6):
        # Keep J's contact rows, shrink what its free direction does to ε.
        J_eps = J - (1 - eps) * (J @ still) @ still.T
        zeta = spin_joint_twist(J_eps, p, n)
        rates = np.linalg.lstsq(J_eps, zeta, rcond=None)[0]
        assert np.linalg.norm(rates) <= 1 / (2 * SPIN_DAMPING) * (1 + 1e-9)
        assert np.linalg.norm(zeta) <= 2 * eps * np.linalg.norm(J @ still) ** 2 / SPIN_DAMPING**2
