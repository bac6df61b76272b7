"""The scenarios: the paper's Section 5 experiment and the three-finger demonstration.

:func:`build` makes the hand (:mod:`sim.models`) with the configured physics mismatch,
wires the CoSAM² pipeline of :mod:`motion` to it with the selected ``grasp_forces``
method as the Grasping Force Generator, and :func:`make_loop` puts both into the closed
loop (:mod:`sim.loop`) with the configured sensors and disturbances.

Section 5 (paper): two flat fingertips, initial contacts α_o1 = (8°, 90°), α_o2 =
(6°, −90°) (ψ = 0, α_f = 0; the MLS sphere chart, docs/conventions.md), the ball
translated 100 mm along z, compliance on the fingertip normal only, `K_c[2][2]` = 0.02
(m/s)/N — read as a fingertip velocity per newton of force error, the paper's units not
being stated — and λ = 0.1 /s in eq. (7).  The grasp quality is eq. (8),
f = ‖p₂ − p₁‖², maximal (4ρ²) at an antipodal grasp.  The default K_c is smaller than
the paper's, for a delay margin (:data:`sim.config.DEFAULT_K_NORMAL`; docs/simulation.md,
"Default gains").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import cast

import numpy as np

from grasp_forces import solve
from motion.compliance import ComplianceMotionController, section5_gain
from motion.coordinated import CoordinatedMotionGenerator
from motion.forces import GraspForceGenerator
from motion.kinematics import DLSInverseKinematics
from motion.object_motion import ObjectMotionGenerator, StraightLineMotion, WaypointMotion
from motion.pipeline import CoSAM2Pipeline, sensed_contacts
from motion.quality import (
    ContactDistanceQuality,
    GraspMapQuality,
    QualityFunction,
    characteristic_length,
)
from motion.rigid import exp_so3
from motion.types import ControlCommand, CoordinatedMotion, FingerCommand, SensedState
from sim.config import ExperimentConfig
from sim.disturbances import FailingSolver
from sim.loop import ClosedLoop, LoopConfig
from sim.models import ContactSettings, HandModel, joint_limits, three_finger_hand, two_finger_ball
from sim.sensing import fingertip_surface, object_surface

#: Task-space weights of the three-finger hand's IK: the fingertip point velocity only.
POINT_VELOCITY_ROWS = (1.0, 1.0, 1.0, 0.0, 0.0, 0.0)


@dataclass
class Scenario:
    """A hand, its pipeline and the acquisition controller, ready to run.

    ``hand.settings.friction`` is the simulated μ (``config.physics_mu`` when set); the
    controller's μ is its Grasping Force Generator's (:attr:`controller_mu`)."""

    hand: HandModel
    pipeline: CoSAM2Pipeline
    config: ExperimentConfig
    target_pose: np.ndarray  # the final commanded object pose g_po^d (4×4)
    contact_model: str

    @property
    def controller_mu(self) -> float:
        """The μ the Grasping Force Generator plans with."""
        return float(cast(GraspForceGenerator, self.pipeline.force_generator).mu)

    @property
    def quality(self) -> QualityFunction:
        """The Coordinated Motion Generator's grasp quality f(α_o)."""
        return cast(CoordinatedMotionGenerator, self.pipeline.coordinator).quality

    @property
    def object_motion(self) -> ObjectMotionGenerator:
        """The Object Motion Generator, with its task reference g_d(t)."""
        return cast(ObjectMotionGenerator, self.pipeline.object_motion)

    def acquire(self, sensed: SensedState, dt: float) -> ControlCommand:
        """Grasp acquisition on the weld: eq. (22) with V^d = 0, i.e. only the compliance
        term drives the fingers towards the optimal grasping forces (no motion without
        forces)."""
        p = self.pipeline
        contacts = sensed_contacts(p.object_surface, p.fingertip_surfaces, sensed)
        target = p.object_motion.target(sensed.time, sensed.g_po)
        forces = p.force_generator.forces(contacts, target.wrench)
        still = [np.zeros(6)] * len(contacts)
        measured = [f.wrench for f in sensed.fingers] if forces.success else [None] * len(contacts)
        twists = p.compliance.twists(still, forces.fingertip_wrenches, measured)
        fingers = []
        for i, (f, V) in enumerate(zip(sensed.fingers, twists)):
            jacobian = f.jacobian if f.jacobian is not None else p.ik.jacobian(i, f.theta)
            theta, theta_dot = p.ik.joint_step(i, f.theta, V, jacobian, dt)
            fingers.append(FingerCommand(theta=theta, theta_dot=theta_dot, twist=np.asarray(V)))
        motion = CoordinatedMotion(
            fingertip_twists=still,
            alpha_o_dot=[np.zeros(2)] * len(contacts),
            quality=self.quality.value([eta.alpha_o for eta in contacts]),
        )
        return ControlCommand(
            time=sensed.time,
            fingers=fingers,
            object_target=target,
            contacts=contacts,
            motion=motion,
            forces=forces,
        )


def _scale_object_mass(hand: HandModel, factor: float) -> None:
    """The simulated object's mass × ``factor``; MuJoCo derives the inertia from the
    geom's mass and shape, so it scales by the same factor (``hand.obj.mass``, which the
    controller reads, stays nominal)."""
    geom = hand.root.find("geom", hand.obj.geom)
    geom.mass = float(geom.mass) * factor


def _hand(config: ExperimentConfig) -> tuple[HandModel, ContactSettings]:
    """The scenario's hand with the physics mismatch of ``config``, and its nominal settings."""

    def make(settings: ContactSettings | None = None) -> HandModel:
        if config.scenario == "section-5":
            return two_finger_ball(settings=settings)
        return three_finger_hand("ball", settings=settings)

    nominal = make().settings
    settings = (
        nominal if config.physics_mu is None else replace(nominal, friction=config.physics_mu)
    )
    hand = make(settings=settings)
    if config.mass_scale != 1.0:
        _scale_object_mass(hand, config.mass_scale)
    return hand, nominal


def force_solve(config: ExperimentConfig):
    """The Grasping Force Generator's solver: ``grasp_forces.solve``, made to fail every
    ``config.fail_every``-th call where that is set (:class:`sim.disturbances.FailingSolver`)."""
    return FailingSolver(solve, config.fail_every, config.fail_kind) if config.fail_every else solve


def build(config: ExperimentConfig) -> Scenario:
    """Hand + pipeline for ``config`` (Figure 1's modules, motion's defaults)."""
    hand, nominal = _hand(config)
    if config.scenario == "section-5":
        model, gains = "sf", section5_gain(config.k_normal)
        resolution = "fingertip"
        ik = DLSInverseKinematics(None, 1e-4, *joint_limits(hand))
    else:
        # Point contacts with friction on hemispherical tips: 3 joints realise the
        # contact constraint Bᵀ V = 0 of eq. (4) exactly; compliance on the whole
        # fingertip force, since z_f is not the contact normal on a round tip.
        model, gains = "pcwf", np.diag([config.k_normal] * 3 + [0.0] * 3)
        resolution = "joint"
        # 3 joints cannot set the fingertip orientation: the IK realises the fingertip
        # point velocity (translational rows only); with the joint-space individual law
        # the commanded twist lies in range(J), so this is exact.
        ik = DLSInverseKinematics(None, 1e-3, *joint_limits(hand), weights=POINT_VELOCITY_ROWS)
    obj = object_surface(hand)
    tips = [fingertip_surface(f.tip_shape, f.tip_radius) for f in hand.fingers]
    mu = config.friction_margin * nominal.friction
    torsional = config.friction_margin * nominal.torsional_friction if model == "sf" else None
    start = np.eye(4)
    start[:3, 3] = hand.obj.initial_position
    target = start.copy()
    target[:3, 3] += (0.0, 0.0, config.lift)
    target[:3, :3] = exp_so3(np.array([0.0, 0.0, math.radians(config.rotation_deg)]))
    common = {"gain": config.feedback_gain, "mass": hand.obj.mass}
    motion: ObjectMotionGenerator
    if config.rotation_deg == 0.0:
        motion = StraightLineMotion(
            (0.0, 0.0, config.lift), config.move_time, start_pose=start, **common
        )
    else:
        motion = WaypointMotion([0.0, config.move_time], [start, target], **common)
    quality = (
        ContactDistanceQuality(obj)
        if len(tips) == 2
        else GraspMapQuality(obj, model=model, length=characteristic_length(obj))
    )
    coordinator = CoordinatedMotionGenerator(
        obj,
        tips,
        quality=quality,
        law=config.law,
        lam=config.lam,
        model=model,
        resolution=resolution,
    )
    forces = GraspForceGenerator(
        obj,
        tips,
        mu=mu,
        model=model,
        torsional_mu=torsional,
        method=config.method,
        solver=force_solve(config),
    )
    pipeline = CoSAM2Pipeline(
        obj, tips, motion, coordinator, forces, ComplianceMotionController(gains), ik
    )
    return Scenario(
        hand=hand, pipeline=pipeline, config=config, target_pose=target, contact_model=model
    )


def make_loop(scenario: Scenario) -> ClosedLoop:
    """The closed loop of ``scenario`` at its configured control rate, sensors and pushes."""
    config = scenario.config
    return ClosedLoop(
        scenario.hand,
        scenario.pipeline,
        LoopConfig(
            control_rate_hz=config.control_rate_hz,
            noise=config.noise,
            latency=config.latency,
            pushes=config.pushes,
            max_failed_ticks=config.max_failed_ticks,
        ),
        acquire=scenario.acquire,
    )
