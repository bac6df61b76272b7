"""The scenarios: the paper's Section 5 experiment and the three-finger demonstration.

Each scenario builds a hand (:mod:`sim.models`), wires the CoSAM² pipeline of
:mod:`motion` to it with the selected ``grasp_forces`` method as the Grasping Force
Generator, runs it in closed loop (:mod:`sim.loop`) and reduces the log to the time
series of Figures 6–8 and the pass-bar metrics.

Section 5 (paper): two flat fingertips, initial contacts α_o1 = (8°, 90°), α_o2 =
(6°, −90°) (ψ = 0, α_f = 0; the MLS sphere chart, ../shared/notes/cosam2-math.md §5),
the ball translated 100 mm along z, compliance on the fingertip normal only,
K_c[2][2] = 0.02 (m/s)/N — read as a fingertip velocity per newton of force error, the
paper's units not being stated — and λ = 0.1 /s in eq. (7).  The grasp quality is
eq. (8), f = ‖p₂ − p₁‖², maximal (4ρ²) at an antipodal grasp.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from motion.compliance import ComplianceMotionController, section5_gain
from motion.contact_kinematics import force_frame
from motion.coordinated import CoordinatedMotionGenerator
from motion.forces import GraspForceGenerator
from motion.kinematics import DLSInverseKinematics
from motion.object_motion import StraightLineMotion, WaypointMotion
from motion.pipeline import CoSAM2Pipeline, sensed_contacts
from motion.quality import ContactDistanceQuality, GraspMapQuality, characteristic_length
from motion.rigid import exp_so3, log_so3
from motion.types import SensedState
from sim.loop import ClosedLoop, LoopConfig, RunLog, check_forces
from sim.models import HandModel, three_finger_hand, two_finger_ball
from sim.sensing import SensorNoise, fingertip_surface, object_surface

SCENARIOS = ("section-5", "three-finger")
LAWS = ("coordinated", "individual")
#: Task-space weights of the three-finger hand's IK: the fingertip point velocity only.
POINT_VELOCITY_ROWS = (1.0, 1.0, 1.0, 0.0, 0.0, 0.0)


def force_methods() -> tuple[str, ...]:
    """The Grasping Force Generator methods ``grasp_forces`` offers."""
    from grasp_forces import available_methods

    return tuple(sorted(available_methods()))


#: Default Grasping Force Generator of both scenarios: the paper's BHM (grasp_forces'
#: ``bhm``), as issue 5 asks for the three-finger hand.
DEFAULT_METHOD = "bhm"


@dataclass(frozen=True)
class ExperimentConfig:
    """One run.  Lengths m, times s, angles as named.

    lift: translation along +z; rotation_deg: rotation about the vertical axis;
    move_time: duration of the quintic move (then held); k_normal: K_c gain,
    (m/s)/N; friction_margin: the force solver's μ as a fraction of the simulator's
    (forces optimal for μ_solver lie strictly inside the true cone); feedback_gain:
    object-pose feedback k_p (1/s) of the Object Motion Generator; transient_s: time
    after release excluded from the force-tracking metric.
    """

    scenario: str = "section-5"
    method: str = DEFAULT_METHOD
    law: str = "coordinated"
    lam: float = 0.1
    duration: float = 10.0
    lift: float = 0.1
    rotation_deg: float = 0.0
    move_time: float = 5.0
    k_normal: float = 0.02
    friction_margin: float = 0.5
    feedback_gain: float = 2.0
    control_rate_hz: float = 500.0
    transient_s: float = 1.0
    noise: SensorNoise = field(default_factory=SensorNoise)
    latency: int = 0

    def __post_init__(self) -> None:
        if self.scenario not in SCENARIOS:
            raise ValueError(f"scenario must be one of {SCENARIOS}, got {self.scenario!r}")
        methods = force_methods()
        if self.method not in methods:
            raise ValueError(f"method must be one of {list(methods)}, got {self.method!r}")
        if self.law not in LAWS:
            raise ValueError(f"law must be one of {LAWS}, got {self.law!r}")
        for name in ("duration", "move_time", "control_rate_hz"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value}")
        if not (math.isfinite(self.lam) and self.lam >= 0):
            raise ValueError(f"lam must be a non-negative number, got {self.lam}")
        if not 0 < self.friction_margin <= 1:
            raise ValueError(f"friction_margin must be in (0, 1], got {self.friction_margin}")
        if not self.k_normal > 0:
            raise ValueError(f"k_normal must be positive, got {self.k_normal}")

    @classmethod
    def three_finger(cls, **changes) -> "ExperimentConfig":
        base = dict(scenario="three-finger", law="individual", lam=0.0, duration=6.0, lift=0.05,
                    rotation_deg=30.0, move_time=4.0)
        base.update(changes)
        return cls(**base)

    @classmethod
    def for_scenario(cls, name: str, **changes) -> "ExperimentConfig":
        """The defaults of scenario ``name`` (:data:`SCENARIOS`) with ``changes``."""
        if name == "three-finger":
            return cls.three_finger(**changes)
        return cls(scenario=name, **changes)


def _joint_limits(hand: HandModel) -> tuple[list[np.ndarray], list[np.ndarray]]:
    physics = hand.physics()
    lower, upper = [], []
    for finger in hand.fingers:
        ranges = np.array([physics.named.model.jnt_range[j] for j in finger.joints])
        lower.append(ranges[:, 0])
        upper.append(ranges[:, 1])
    return lower, upper


@dataclass
class Scenario:
    """A hand, its pipeline and the acquisition controller, ready to run."""

    hand: HandModel
    pipeline: CoSAM2Pipeline
    config: ExperimentConfig
    target_pose: np.ndarray  # the final commanded object pose g_po^d (4×4)
    contact_model: str

    def acquire(self, sensed: SensedState, dt: float) -> list[np.ndarray]:
        """Grasp acquisition on the weld: eq. (22) with V^d = 0, i.e. only the compliance
        term drives the fingers towards the optimal grasping forces."""
        p = self.pipeline
        contacts = sensed_contacts(p.object_surface, p.fingertip_surfaces, sensed)
        target = p.object_motion.target(sensed.time, sensed.g_po)
        forces = p.force_generator.forces(contacts, target.wrench)
        check_forces(forces, sensed.time)
        twists = p.compliance.twists([np.zeros(6)] * len(contacts), forces.fingertip_wrenches,
                                     [f.wrench for f in sensed.fingers])
        return [p.ik.joint_step(i, f.theta, V, f.jacobian, dt)[1] * dt
                for i, (f, V) in enumerate(zip(sensed.fingers, twists))]


def build(config: ExperimentConfig) -> Scenario:
    """Hand + pipeline for ``config`` (Figure 1's modules, motion's defaults)."""
    if config.scenario == "section-5":
        hand = two_finger_ball()
        model, gains = "sf", section5_gain(config.k_normal)
        resolution = "fingertip"
        ik = DLSInverseKinematics(None, 1e-4, *_joint_limits(hand))
    else:
        hand = three_finger_hand("ball")
        # Point contacts with friction on hemispherical tips: 3 joints realise the
        # contact constraint Bᵀ V = 0 of eq. (4) exactly; compliance on the whole
        # fingertip force, since z_f is not the contact normal on a round tip.
        model, gains = "pcwf", np.diag([config.k_normal] * 3 + [0.0] * 3)
        resolution = "joint"
        # 3 joints cannot set the fingertip orientation: the IK realises the fingertip
        # point velocity (translational rows only); with the joint-space individual law
        # the commanded twist lies in range(J), so this is exact.
        ik = DLSInverseKinematics(None, 1e-3, *_joint_limits(hand), weights=POINT_VELOCITY_ROWS)
    obj = object_surface(hand)
    tips = [fingertip_surface(f.tip_shape, f.tip_radius) for f in hand.fingers]
    settings = hand.settings
    mu = config.friction_margin * settings.friction
    torsional = config.friction_margin * settings.torsional_friction if model == "sf" else None
    start = np.eye(4)
    start[:3, 3] = hand.obj.initial_position
    target = start.copy()
    target[:3, 3] += (0.0, 0.0, config.lift)
    target[:3, :3] = exp_so3(np.array([0.0, 0.0, math.radians(config.rotation_deg)]))
    common = dict(gain=config.feedback_gain, mass=hand.obj.mass)
    if config.rotation_deg == 0.0:
        motion = StraightLineMotion((0.0, 0.0, config.lift), config.move_time, start_pose=start, **common)
    else:
        motion = WaypointMotion([0.0, config.move_time], [start, target], **common)
    quality = (ContactDistanceQuality(obj) if len(tips) == 2
               else GraspMapQuality(obj, model=model, length=characteristic_length(obj)))
    coordinator = CoordinatedMotionGenerator(obj, tips, quality=quality, law=config.law, lam=config.lam,
                                             model=model, resolution=resolution)
    forces = GraspForceGenerator(obj, tips, mu=mu, model=model, torsional_mu=torsional, method=config.method)
    pipeline = CoSAM2Pipeline(obj, tips, motion, coordinator, forces, ComplianceMotionController(gains), ik)
    return Scenario(hand=hand, pipeline=pipeline, config=config, target_pose=target, contact_model=model)


def make_loop(scenario: Scenario) -> ClosedLoop:
    """The closed loop of ``scenario`` at its configured control rate and sensor model."""
    config = scenario.config
    return ClosedLoop(scenario.hand, scenario.pipeline,
                      LoopConfig(control_rate_hz=config.control_rate_hz, noise=config.noise, latency=config.latency),
                      acquire=scenario.acquire)


def run(config: ExperimentConfig, on_tick=None) -> tuple[Scenario, RunLog]:
    """Build and run one scenario; ``on_tick(loop)`` is called after every control tick."""
    scenario = build(config)
    return scenario, make_loop(scenario).run(config.duration, on_tick)


# Reduction to time series and metrics ----------------------------------------------


def _measured_contact_forces(scenario: Scenario, tick) -> list[np.ndarray]:
    """x_i^m: the measured force on the object in the contact frame C_i of the sensed
    contact (f_t1, f_t2, f_n[, m_n]) — Figure 8's 'measured grasping forces'."""
    obj = scenario.pipeline.object_surface
    R_po = tick.truth.g_po[:3, :3]
    out = []
    for eta, finger in zip(tick.command.contacts, tick.truth.fingers):
        R_pc = R_po @ force_frame(obj, eta)[:3, :3]
        f = R_pc.T @ finger.contact.force
        m_n = (R_pc.T @ finger.contact.torque)[2]
        out.append(np.append(f, m_n) if scenario.contact_model == "sf" else f)
    return out


def time_series(scenario: Scenario, log: RunLog) -> dict[str, np.ndarray]:
    """Per-tick arrays (index 0 = tick, then finger/component axes where present)."""
    ticks = log.ticks
    if not ticks:
        return {"time": np.zeros(0)}
    mu = scenario.hand.settings.friction
    mu_t = scenario.hand.settings.torsional_friction
    t = np.array([k.time for k in ticks])
    position = np.array([k.truth.g_po[:3, 3] for k in ticks])
    # The object motion commanded at each tick's time: the task's reference g_d(t) (not
    # the final goal, and at the true time even when the sensors lag).
    motion = scenario.pipeline.object_motion
    reference = [motion.reference(k.time - motion.t0)[0] for k in ticks]
    target = np.array([g[:3, 3] for g in reference])
    rotation_error = np.array([math.degrees(np.linalg.norm(log_so3(g[:3, :3].T @ k.truth.g_po[:3, :3])))
                               for g, k in zip(reference, ticks)])
    alpha_o = np.array([[c.alpha_o for c in k.command.contacts] for k in ticks])
    alpha_f = np.array([[c.alpha_f for c in k.command.contacts] for k in ticks])
    psi = np.array([[c.psi for c in k.command.contacts] for k in ticks])
    x_desired = np.array([[np.asarray(x) for x in k.command.forces.contact_forces] for k in ticks])
    x_measured = np.array([_measured_contact_forces(scenario, k) for k in ticks])
    f_n = np.array([[f.contact.normal_force for f in k.truth.fingers] for k in ticks])
    f_t = np.array([[f.contact.tangential_force for f in k.truth.fingers] for k in ticks])
    m_n = np.array([[abs(f.contact.torque @ f.contact.normal) for f in k.truth.fingers] for k in ticks])
    with np.errstate(divide="ignore", invalid="ignore"):
        friction_ratio = np.where(f_n > 0, f_t / (mu * f_n), np.inf)
        cone_ratio = np.where(f_n > 0, np.sqrt((f_t / mu) ** 2 + (m_n / mu_t) ** 2) / f_n, np.inf) \
            if scenario.contact_model == "sf" else friction_ratio
    slip = np.cumsum([k.slip_speed for k in ticks], axis=0) * log.control_dt
    spin_slip = np.cumsum([k.spin_speed for k in ticks], axis=0) * log.control_dt
    normals = np.array([[f.contact.normal for f in k.truth.fingers] for k in ticks])
    series = dict(time=t, object_position=position, target_position=target,
                  object_position_error=np.linalg.norm(position - target, axis=1),
                  object_rotation_error_deg=rotation_error,
                  quality=np.array([k.command.quality for k in ticks]),
                  alpha_o=alpha_o, alpha_f=alpha_f, psi=psi, x_desired=x_desired, x_measured=x_measured,
                  normal_force=f_n, tangential_force=f_t, friction_ratio=friction_ratio,
                  cone_ratio=cone_ratio, slip=slip, spin_slip=spin_slip, solver_success=np.array([k.command.forces.success
                                                                              for k in ticks]))
    if len(scenario.hand.fingers) == 2:
        cosine = np.clip(-np.einsum("ij,ij->i", normals[:, 0], normals[:, 1]), -1.0, 1.0)
        series["antipodal_error_deg"] = np.degrees(np.arccos(cosine))
    return series


#: Relative errors of ``force_tracking_error`` are taken against at least this fraction
#: of the run's largest desired contact force, so a finger asked for (almost) no force
#: is judged against the grasp's force scale instead of dividing by ‖x^d‖ ≈ 0.
FORCE_TRACKING_FLOOR = 0.01


def force_tracking_error(series: dict[str, np.ndarray], transient_s: float,
                         torsional_length: float | None = None) -> tuple[float | None, float | None]:
    """(max, RMS) over t ≥ transient_s and fingers of ‖W(x_i^m − x_i^d)‖ / max(‖W x_i^d‖, floor).

    x_i are the contact forces in the contact frame C_i (Figures 7 and 8): (f_t1, f_t2,
    f_n) and, for a soft finger (``torsional_length`` μ_t given), the spin moment m_n,
    weighted by W = diag(1, 1, 1, 1/μ_t) so that m_n counts as the normal force it
    takes in the friction cone.  floor = FORCE_TRACKING_FLOOR × the largest ‖W x_i^d‖
    over that window.  None when the run ended before transient_s or asked for no force.
    """
    keep = series["time"] >= transient_s
    if not keep.any():
        return None, None
    d, m = series["x_desired"][keep], series["x_measured"][keep]
    weights = np.ones(d.shape[-1])
    if d.shape[-1] == 4:
        if torsional_length is None or not torsional_length > 0:
            raise ValueError("a soft-finger contact needs its torsional friction length μ_t > 0")
        weights[3] = 1.0 / torsional_length
    scale = np.linalg.norm(d * weights, axis=2)
    floor = FORCE_TRACKING_FLOOR * float(np.max(scale))
    if not floor > 0:
        return None, None
    rel = np.linalg.norm((m - d) * weights, axis=2) / np.maximum(scale, floor)
    return float(np.max(rel)), float(np.sqrt(np.mean(rel ** 2)))


def summary(scenario: Scenario, log: RunLog, series: dict[str, np.ndarray]) -> dict:
    """The pass-bar metrics of issue 5 (docs/simulation.md lists every key); metrics of
    a run with no control tick (aborted during acquisition) are None."""
    config = scenario.config
    settings = scenario.hand.settings
    out = dict(
        scenario=config.scenario, method=config.method, law=config.law, lam=config.lam,
        duration_s=config.duration, simulated_s=len(log.ticks) * log.control_dt,
        control_rate_hz=1.0 / log.control_dt, physics_timestep_s=log.timestep,
        dropped=bool(log.dropped), drop_reason=log.drop_reason or None, drop_time_s=log.drop_time,
        aborted=bool(log.aborted), abort_reason=log.abort_reason or None,
        object_position_error_final_m=None, object_goal_error_final_m=None, object_lift_final_m=None, object_rotation_error_final_deg=None,
        antipodal_error_initial_deg=None, antipodal_error_final_deg=None,
        force_tracking_error_rel=None, force_tracking_error_rel_rms=None, force_tracking_after_s=config.transient_s,
        max_friction_ratio=None, max_cone_ratio=None, max_slip_m=None, max_spin_slip_deg=None, quality_initial=None, quality_final=None,
        contacts_final_deg=None, solver_failures=0, friction_mu=settings.friction,
        solver_mu=config.friction_margin * settings.friction, k_normal=config.k_normal, config=asdict(config),
    )
    if len(scenario.hand.fingers) == 2:
        out["quality_optimal"] = 4 * scenario.hand.obj.size[0] ** 2
    if not len(series["time"]):
        return out
    final = series["object_position"][-1]
    mu_t = settings.torsional_friction if scenario.contact_model == "sf" else None
    track_max, track_rms = force_tracking_error(series, config.transient_s, mu_t)
    out.update(
        object_position_error_final_m=float(series["object_position_error"][-1]),
        object_goal_error_final_m=float(np.linalg.norm(final - scenario.target_pose[:3, 3])),
        object_lift_final_m=float(final[2] - scenario.hand.obj.initial_position[2]),
        object_rotation_error_final_deg=float(series["object_rotation_error_deg"][-1]),
        force_tracking_error_rel=track_max, force_tracking_error_rel_rms=track_rms,
        max_friction_ratio=float(np.max(series["friction_ratio"])),
        max_cone_ratio=float(np.max(series["cone_ratio"])),
        max_slip_m=float(np.max(series["slip"][-1])),
        max_spin_slip_deg=float(np.degrees(np.max(series["spin_slip"][-1]))),
        quality_initial=float(series["quality"][0]), quality_final=float(series["quality"][-1]),
        contacts_final_deg=np.degrees(series["alpha_o"][-1]).round(4).tolist(),
        solver_failures=int(np.sum(~series["solver_success"])),
    )
    if "antipodal_error_deg" in series:
        out["antipodal_error_initial_deg"] = float(series["antipodal_error_deg"][0])
        out["antipodal_error_final_deg"] = float(series["antipodal_error_deg"][-1])
    return out


def plot_options(scenario: Scenario) -> dict:
    """The scenario-dependent keywords of :func:`sim.plots.write_plots`: the fingertip
    chart, the torsional friction length that scales the m_n axis, the quality's label."""
    quality = scenario.pipeline.coordinator.quality
    label = (f"σ_min of G, moment rows / {1000 * quality.length:g} mm" if isinstance(quality, GraspMapQuality)
             else None)
    return dict(fingertip=scenario.hand.fingers[0].tip_shape,
                moment_length=scenario.hand.settings.torsional_friction, quality_label=label)
