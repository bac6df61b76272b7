"""Defaults of a loaded hand's demo (docs/hands.md), importable without MuJoCo."""

#: Grasp presets: the contacts of the fingers after the thumb (the spec's next fingers, in
#: its order) as (azimuth, elevation) in degrees on the ball: azimuth about the palm
#: normal from the point opposite the thumb's contact, elevation above the equator (the
#: thumb's contact is on the equator).  ``tripod-poor`` is a deliberately poor tripod for
#: the coordinated law to improve: the index and middle contacts 12° above the equator
#: (σ_min of the grasp map 0.786 against the tripod's 0.811).
PRESETS: dict[str, tuple[tuple[float, float], ...]] = {
    "pinch": ((0.0, 0.0),),
    "tripod": ((-35.0, 0.0), (35.0, 0.0)),
    "tripod-poor": ((-35.0, 12.0), (35.0, 12.0)),
    "four": ((-55.0, 0.0), (0.0, 0.0), (55.0, 0.0)),
}
#: Grasp presets: how many fingers of the spec, in its order (thumb first).
GRASPS = {name: 1 + len(contacts) for name, contacts in PRESETS.items()}
#: MuJoCo's condim at the fingertips per grasp (3 otherwise: point contacts with friction).
#: Two point contacts cannot resist a moment about the line through them: the pinch
#: needs soft-finger contacts, torsional friction (condim 4, MuJoCo's elliptic cone is the
#: soft-finger cone), and the controller follows the condim (:func:`contact_model`).
PAD_CONDIM = {"pinch": 4}


def contact_model(condim: int) -> str:
    """The controller's contact model for MuJoCo's fingertip condim: "sf" with torsional
    friction (4 or 6), else "pcwf"."""
    return "sf" if condim >= 4 else "pcwf"


#: λ of the coordinated law on a loaded hand (1/s, the gradient in the object's metric
#: scaled to its radius; docs/hands.md, "The coordinated law").
COORDINATED_LAM = 1.0
#: Controller gains of a loaded hand: the compliance gain K_c[2][2] ((m/s)/N) and the
#: object-pose feedback k_p (1/s).  The scenario defaults of :mod:`sim.config` are chosen
#: for the Section 5 pads' stiffness and its delay margin (docs/simulation.md, "Default
#: gains"); a loaded hand's tips are stiffer capsules on position servos, and these are the
#: gains its pass bars were measured with (docs/hands.md).
K_NORMAL, FEEDBACK_GAIN = 0.02, 2.0
#: The torsional compliance of soft-finger contacts (docs/hands.md, "The pinch"): per
#: control tick the spin-moment error shrinks by the factor 1 − κ k_t Δt, κ the torsional
#: stiffness the loop sees (N·m/rad; on the Allegro-like pinch, measured from the error's
#: growth at an unstable gain), so the gain k_t = TORSIONAL_LOOP_GAIN / (κ Δt) keeps the
#: loop a factor 4 inside its stability limit κ k_t Δt < 2 at any control rate.
TORSIONAL_STIFFNESS, TORSIONAL_LOOP_GAIN = 1.07, 0.5
#: The object: a 50 mm ball of 0.1 kg.
OBJECT_RADIUS = 0.025
OBJECT_MASS = 0.1
#: The task: lift (m), then turn about the palm normal (deg), ending at these times (s),
#: and the run's duration (s).
LIFT, ROTATE_DEG, LIFT_END, ROTATE_END, DURATION = 0.03, 20.0, 2.0, 4.0, 5.0
#: The built-in loaded-hand scenario of ``cosam demo --scenario``, and the scenario name
#: of a user's hand in ``summary.json``.
HAND_SCENARIO, USER_HAND = "allegro-like", "hand"
#: The pass bars of a loaded hand (``cosam demo --check``).
HAND_PASS_BARS = {
    "object_position_error_final_m": ("≤", 0.002),
    "object_rotation_error_final_deg": ("≤", 1.0),
    "force_tracking_error_rel": ("≤", 0.10),
    "max_friction_ratio": ("<", 0.95),
    "max_slip_m": ("≤", 0.001),
    "other_contacts_max_force_N": ("≤", 0.0),
}
#: The approach: the pre-shape's fingertips this far (m) from their contacts along the
#: contact normals, closing on the object in this time (s) (docs/hands.md).
STANDOFF, APPROACH_S = 0.015, 0.4
