"""A loaded hand's scenario: the CoSAM² pipeline wired to it (docs/hands.md).

As the three-finger hand's (docs/simulation.md): point contacts with friction on round
tips, compliance on the whole fingertip force, the fingertip point velocity realised by
the IK — here :class:`sim.hands.kinematics.MujocoFingerKinematics` — and the grasp
quality σ_min of the grasp map.  Where MuJoCo's condim has torsional friction (the
pinch) the contacts are soft fingers: in the force distribution, in the motion law's
spin task, in a torsional compliance on the spin moment, and in an IK that realises
the whole fingertip twist (docs/hands.md, "The pinch").  The task: lift along +z, then
turn about the palm normal.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from motion.compliance import ComplianceMotionController, spin_joint_twist, spin_twist
from motion.coordinated import CoordinatedMotionGenerator
from motion.forces import GraspForceGenerator
from motion.object_motion import WaypointMotion
from motion.pipeline import CoSAM2Pipeline
from motion.quality import GraspMapQuality, characteristic_length
from motion.rigid import exp_so3
from motion.types import FingerSensing
from sim.config import ExperimentConfig
from sim.hands.approach import LoadedHand, run_approach, to_preshape
from sim.hands.defaults import (
    LIFT,
    LIFT_END,
    ROTATE_DEG,
    ROTATE_END,
    TORSIONAL_LOOP_GAIN,
    TORSIONAL_STIFFNESS,
    contact_model,
)
from sim.hands.kinematics import MujocoFingerKinematics
from sim.loop import ClosedLoop, RunLog
from sim.models import HandModel
from sim.scenarios import POINT_VELOCITY_ROWS, Scenario, force_solve, make_loop
from sim.sensing import fingertip_surface, object_surface


def task_poses(hand: HandModel, lift: float, rotate_deg: float) -> list[np.ndarray]:
    """Start, lifted and lifted-and-turned object poses (4×4, palm frame)."""
    start = np.eye(4)
    start[:3, 3] = hand.obj.initial_position
    lifted = start.copy()
    lifted[2, 3] += lift
    turned = lifted.copy()
    normal = np.asarray(hand.palm_normal, dtype=float)
    turned[:3, :3] = exp_so3(math.radians(rotate_deg) * normal / np.linalg.norm(normal))
    return [start, lifted, turned]


class FeedforwardPipeline(CoSAM2Pipeline):
    """The CoSAM² pipeline that also gives, each step, the joint rates of the desired
    fingertip motion alone (``motion_rates``: the IK of the Coordinated Motion Generator's
    twists V^d, without the force correction of eq. 22, resolved in the IK's own call) —
    the rates the Joint Level Controller feeds forward through the servos' lag
    (:mod:`sim.joint_control`).  Each step first gives the Coordinated Motion Generator the
    sensed joint positions, for its steering's joint-limit damper."""

    def __init__(self, *args, **kwargs):
        kwargs["motion_rates"] = True
        super().__init__(*args, **kwargs)
        #: The motion rate of every finger from the last step (None before the first).
        self.last_motion_rates: list[np.ndarray | None] | None = None

    def step(self, sensed, dt):
        if isinstance(self.coordinator, CoordinatedMotionGenerator):
            self.coordinator.joint_positions = [f.theta for f in sensed.fingers]
        if isinstance(self.compliance, ComplianceMotionController) and self.compliance.torsional:
            self.compliance.spin_axes = [
                self._spin_axes(i, sensed.g_po, f) for i, f in enumerate(sensed.fingers)
            ]
        command = super().step(sensed, dt)
        self.last_motion_rates = [f.motion_rate for f in command.fingers]
        return command

    def _spin_axes(
        self, finger: int, g_po: np.ndarray, sensed: FingerSensing
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """(ξ_i, ζ_i) of a finger's sensed contact (:func:`motion.compliance.spin_twist`,
        :func:`motion.compliance.spin_joint_twist`; contact point and inward normal in O),
        or None where it has no tactile reading."""
        if sensed.contact_point is None or sensed.contact_normal is None:
            return None
        R_pf, p_pf = sensed.g_pf[:3, :3], sensed.g_pf[:3, 3]
        R_po, p_po = g_po[:3, :3], g_po[:3, 3]
        point = R_pf.T @ (R_po @ sensed.contact_point + p_po - p_pf)
        normal = R_pf.T @ (R_po @ sensed.contact_normal)
        J = (
            sensed.jacobian
            if sensed.jacobian is not None
            else self.ik.jacobian(finger, sensed.theta)
        )
        return spin_twist(point, normal), spin_joint_twist(J, point, normal)

    def feedforward(self, finger: int) -> np.ndarray | None:
        """The motion rate of ``finger`` from the last step (None before the first)."""
        return None if self.last_motion_rates is None else self.last_motion_rates[finger]


def torsional_gain(control_rate_hz: float) -> float:
    """k_t ((rad/s)/(N·m)) of the torsional compliance at this control rate: the loop gain
    TORSIONAL_LOOP_GAIN per tick on the torsional stiffness TORSIONAL_STIFFNESS
    (:mod:`sim.hands.defaults`)."""
    return TORSIONAL_LOOP_GAIN * control_rate_hz / TORSIONAL_STIFFNESS


#: Trust region of the coordinated law's steering (rad/s per finger): at most 2 mrad per
#: 2 ms control tick, about 0.1 mm at a 50 mm fingertip, far inside the 1.5 mm preload
#: of the contacts (docs/hands.md, "The coordinated law").
MAX_STEER = 1.0


def build_hand_scenario(
    hand: HandModel,
    config: ExperimentConfig,
    lift: float = LIFT,
    rotate_deg: float = ROTATE_DEG,
    times: tuple[float, float] = (LIFT_END, ROTATE_END),
) -> Scenario:
    """The pipeline for ``hand`` with ``config``'s law, λ, force method and gains."""
    model, gains = (
        contact_model(hand.settings.pad_condim),
        np.diag([config.k_normal] * 3 + [0.0] * 3),
    )
    soft = model == "sf"
    torsional = config.friction_margin * hand.settings.torsional_friction if soft else None
    # A soft finger's IK realises the whole twist (W = I): the point-velocity rows of a
    # round tip's centre cannot see its spin about the contact normal, which carries the
    # spin task and the torsional compliance (docs/hands.md, "The pinch").
    ik = MujocoFingerKinematics(hand, 1e-3, weights=None if soft else POINT_VELOCITY_ROWS)
    obj = object_surface(hand)
    tips = [fingertip_surface(f.tip_shape, f.tip_radius) for f in hand.fingers]
    poses = task_poses(hand, lift, rotate_deg)
    motion = WaypointMotion([0.0, *times], poses, gain=config.feedback_gain, mass=hand.obj.mass)
    length = characteristic_length(obj)
    quality = GraspMapQuality(obj, model=model, length=length)
    # The motion law keeps point contacts even where the forces use soft fingers: a soft
    # finger's no-spin row fixes every joint rate of a 4-joint finger, and near a
    # singular configuration those rates blow up (the pinch lost a finger at 1.35 s);
    # the spin is the next task instead (docs/hands.md, "The pinch").
    coordinator = CoordinatedMotionGenerator(
        obj,
        tips,
        quality=quality,
        law=config.law,
        lam=config.lam,
        model="pcwf",
        resolution="joint",
        length=length,
        max_steer=MAX_STEER,
        joint_limits=ik.joint_limits,
        spin_task=soft,
    )
    forces = GraspForceGenerator(
        obj,
        tips,
        mu=config.friction_margin * hand.settings.friction,
        model=model,
        torsional_mu=torsional,
        method=config.method,
        solver=force_solve(config),
    )
    pipeline = FeedforwardPipeline(
        obj,
        tips,
        motion,
        coordinator,
        forces,
        ComplianceMotionController(gains, torsional_gain(config.control_rate_hz) if soft else None),
        ik,
    )
    return Scenario(
        hand=hand, pipeline=pipeline, config=config, target_pose=poses[-1], contact_model=model
    )


#: Time (s) the servos settle onto the welded object before the acquisition starts.
SETTLE_S = 0.2


def settle(loop: ClosedLoop, seconds: float = SETTLE_S) -> None:
    """The servos, at the pressed contact setpoints, bring the fingertips onto the welded
    object and the contact transient dies out before the acquisition."""
    model, data = loop.model, loop.data
    data.eq_active[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, loop.hand.hold_weld)] = 1
    for _ in range(round(seconds / model.opt.timestep)):
        loop.joints.substep()
        mujoco.mj_step(model, data)


def run_hand(scenario: Scenario, on_tick=None, loop: ClosedLoop | None = None) -> RunLog:
    """From the pre-shape (a :class:`LoadedHand`'s), approach, settle, acquire and run
    ``scenario`` for its configured duration (in ``loop``, by default
    :func:`sim.scenarios.make_loop`'s).  The time axis: the approach starts at
    t = −(approach + settle + acquisition), the task at t = 0."""
    loop = loop or make_loop(scenario)
    if isinstance(scenario.pipeline, FeedforwardPipeline):
        loop.joints.feedforward = scenario.pipeline.feedforward
    hand = scenario.hand
    if isinstance(hand, LoadedHand):
        legs = to_preshape(loop)
        loop.data.time = -(hand.approach.duration + SETTLE_S + loop.config.acquire_s)
        run_approach(loop, legs, hand.approach.duration)
    settle(loop)
    return loop.run(scenario.config.duration, on_tick)
