"""Coordinated Motion Generator (Section 2): desired object twist → fingertip twists.

Per contact i, with a = Ad_{g_{l_o o}} V_po (the object's twist at the contact, in L_o)
and Ṽ = Ad_{g_{l_o f}} V_pf (corrected eq. 3, docs/motion.md "Eqs. (1)–(3)"):

* individual joint control law, eq. (4): Bᵀ Ṽ = Bᵀ a, its redundancy resolved by a
  minimum norm — of Ṽ in L_o (``resolution="contact"``), of the fingertip body twist
  V_pf in F_i (``"fingertip"``), or of the joint velocities (``"joint"``, needs the
  finger's body Jacobian).  Only the last two let the grasp degrade in Example 2.1
  (docs/motion.md, "The two laws"): "the fingers tend to minimize their own motion".
  ``"rolling"``: the least rolling of the contact (:func:`joint_space_law` with no
  target; the finger moves with the object where it can).
* coordinated law, eqs. (5)–(7): α̇_{o_i} = λ_i ∇_i f(α_o), Ṽ = a − T_i(η_i) α̇_{o_i}.

On a finger with fewer than 6 joints (its Jacobian given) both laws are solved over the
joint velocities instead, as the constrained least squares of :func:`joint_space_law`:
the contact constraints hard, the contact's motion as near λ_i ∇_i f as the joints allow
(docs/motion.md, "Fingers with fewer than 6 joints"); a soft finger's spin, where asked
(``spin_task``), as a damped task after the contact rows (:func:`spin_prioritised`).  On
a finger that realises any twist that problem's solution is the paper's law, computed in
closed form here.

Both keep rolling without slip: the relative contact velocity has zero translation
(and zero spin for SF).  The fingertip twist is V_pf = Ad_{g_{f l_o}} Ṽ.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from functools import cache, partial

import numpy as np

from motion import kernels, mat2
from motion.contact_kinematics import (
    PackedContacts,
    R_psi3,
    montana_rates,
    rolling_block,
    rolling_rate_rows,
    wrench_basis,
)
from motion.kernels import CLOSED_FORM, CONTACT, FINGERTIP, JOINT, JOINT_SPACE
from motion.lstsq import RTOL, min_norm, prioritised_lstsq
from motion.quality import (
    CheckedAlphas,
    ContactDistanceQuality,
    GraspMapQuality,
    QualityFunction,
    characteristic_length,
)
from motion.se3 import adjoint_apply_rp, adjoint_inverse_apply_rp, adjoint_inverse_rp
from motion.surfaces import LocalGeometry, Surface
from motion.types import ContactCoordinates, CoordinatedMotion, DeferredQualityMotion

LAWS = ("coordinated", "individual")
RESOLUTIONS = ("contact", "fingertip", "joint", "rolling")
#: The contact constraints count as met where ‖Bᵀ(Lθ̇ − a)‖ ≤ this × (‖Bᵀa‖ + ‖BᵀL‖‖θ̇‖).
FEASIBILITY_RTOL = 1e-8


def joint_space_law(
    L: np.ndarray,
    a: np.ndarray,
    B: np.ndarray,
    N: np.ndarray,
    target: np.ndarray,
    max_steer: float | None = None,
    room: tuple[np.ndarray, np.ndarray] | None = None,
    spin: bool = False,
) -> tuple[np.ndarray, int, bool]:
    """Eqs. (4)–(7) over one finger's joint velocities θ̇, with Ṽ = L θ̇ (L = Ad_{g_{l_o f}} J)
    (docs/motion.md, "Fingers with fewer than 6 joints"), in priority order:

    1. Bᵀ(L θ̇ − a) = 0: rolling without slip (eq. 4), hard;
    1½. with ``spin``, the relative spin about the contact normal as near zero as the
       joints allow (:func:`spin_prioritised`): a task, not a hard row;
    2. min ‖N(L θ̇ − a) − target‖: the contact's motion M_o α̇_o (N from
       :func:`motion.contact_kinematics.rolling_rate_rows`) nearest ``target`` =
       M_o λ ∇f (eqs. 5–7) in the object's metric;
    3. min ‖ω(L θ̇ − a)‖: no relative rotation beyond that rolling (the spin that a
       point contact leaves free stays zero, as in eq. 5);
    4. min ‖θ̇‖.

    ``max_steer`` (rad/s): a trust region on the steering, the joint rates that the target
    adds to the least-rolling solution θ̇₀ (target 0).  The solution is affine in the
    target, θ̇ = θ̇₀ + D target, so where ‖D target‖ exceeds it the target is scaled by
    s = max_steer/‖D target‖ < 1: the constraints still hold exactly and the steering's
    quality gain is s times the unbounded one, still ≥ 0 (docs/motion.md, "The steering
    bound").

    Returns (θ̇, the number of contact-motion directions step 2 could steer — 2 on a
    finger that realises any twist, 0 where the constraints leave no rolling freedom and
    the law is the individual one — and whether θ̇ meets step 1: where no θ̇ can, e.g. at
    a singular configuration, it meets it in least squares)."""
    E, e = B.T @ L, B.T @ a
    later = [(N @ L, N @ a + target), (L[3:], a[3:])]
    theta_dot, ranks = spin_prioritised(E, e, L, a, spin, later)
    if max_steer is not None and ranks[0] > 0:
        later[0] = (later[0][0], N @ a)
        least = spin_prioritised(E, e, L, a, spin, later)[0]
        steer = theta_dot - least
        scale = steering_scale(steer, max_steer)
        if room is not None:
            scale = min(scale, limit_scale(steer, *room))
        theta_dot = least + scale * steer
    residual = float(np.linalg.norm(E @ theta_dot - e))
    bound = FEASIBILITY_RTOL * (
        float(np.linalg.norm(e)) + float(np.linalg.norm(E)) * float(np.linalg.norm(theta_dot))
    )
    return theta_dot, ranks[0], residual <= bound


#: Damping μ of the spin task (dimensionless: rad/s of spin per rad/s of joint rate): where
#: the joints can spin the fingertip by less than μ per unit joint speed the task fades out
#: instead of asking joint rates up to 1/(2μ) times the spin it wants.
SPIN_DAMPING = 0.05


def spin_prioritised(
    E: np.ndarray,
    e: np.ndarray,
    L: np.ndarray,
    a: np.ndarray,
    spin: bool,
    later: Sequence[tuple[np.ndarray, np.ndarray]],
    damping: float = SPIN_DAMPING,
) -> tuple[np.ndarray, list[int]]:
    """θ̇ of the prioritised tasks E θ̇ = e (the contact rows), then with ``spin`` the spin
    task of a soft finger, then ``later``, then the least ‖θ̇‖
    (:func:`motion.lstsq.prioritised_lstsq`); and the ranks of the ``later`` tasks.

    The spin task (docs/motion.md, "Soft fingers on fewer than 6 joints"): no spin of the
    finger about the contact normal relative to the object, ω_z(L θ̇ − a) = 0 (z of L_o,
    the normal; the last row of a twist in L_o), as far as the freedom Z that the
    contact rows leave allows, in damped least squares: θ̇ = θ̇_c + Z y with y = −Mᵀ r /
    (‖M‖² + damping²), M = L_z Z, r = ω_z(L θ̇_c − a).  Undamped, its joint rates grow
    without bound where the joints lose the spin (M → 0); with the damping they stay
    below |r|/(2 damping).  As a fourth hard row it would fix every joint rate of a
    4-joint finger.  The later tasks act in the freedom left: the directions of Z
    orthogonal to M."""
    n = L.shape[1]
    if not spin:
        theta_dot, _, ranks = prioritised_lstsq([(E, e), *later], n)
        return theta_dot, ranks[1:]
    x, Z, _ = prioritised_lstsq([(E, e)], n)
    M = L[5] @ Z
    if float(M @ M) > 0.0:
        x = x - Z @ (M * (float(L[5] @ x - a[5]) / (float(M @ M) + damping * damping)))
        Z = Z @ np.linalg.svd(M[None, :], full_matrices=True)[2][1:].T
    w, _, ranks = prioritised_lstsq([(A @ Z, b - A @ x) for A, b in later], Z.shape[1])
    return x + Z @ w, ranks


def steering_scale(steer: np.ndarray, max_steer: float) -> float:
    """s = min(1, max_steer/‖steer‖): the factor that keeps the steering joint rates within
    the trust region (docs/motion.md, "The steering bound")."""
    size = float(np.linalg.norm(steer))
    return 1.0 if size <= max_steer else max_steer / size


#: The joint-limit damper of the steering: no joint nearer its limit than LIMIT_MARGIN
#: (rad) is steered towards it, and a farther one at most at (room − margin)/LIMIT_HORIZON.
LIMIT_MARGIN, LIMIT_HORIZON = math.radians(2.0), 0.1


def limit_scale(steer: np.ndarray, room_lower: np.ndarray, room_upper: np.ndarray) -> float:
    """The largest s ≤ 1 with s·|steer_j| ≤ max(r_j − LIMIT_MARGIN, 0)/LIMIT_HORIZON for
    every joint j that ``steer`` moves towards a limit r_j away (a velocity damper): the
    steering slows as a joint nears its range limit and stops short of it, where the
    servo could no longer follow and the contact force would run off its target
    (docs/hands.md, "The coordinated law")."""
    room = np.where(steer > 0.0, room_upper, room_lower)
    allowed = np.maximum(room - LIMIT_MARGIN, 0.0) / LIMIT_HORIZON
    speed = np.abs(steer)
    moving = speed > allowed
    return 1.0 if not moving.any() else float(np.min(allowed[moving] / speed[moving]))


def individual_fingertip_twist(
    B, Ad_lo_f, a, resolution: str, jacobian=None, spin: bool = False
) -> np.ndarray:
    """V_pf solving eq. (4), Bᵀ Ad_{g_{l_o f}} V_pf = Bᵀ a, by minimum norm in the chosen space;
    over the joints with ``spin``, the spin task (:func:`spin_prioritised`) before the
    minimum norm."""
    rhs = B.T @ a
    if resolution == "contact":
        return np.linalg.solve(Ad_lo_f, B @ rhs)
    if resolution == "fingertip":
        return min_norm(B.T @ Ad_lo_f, rhs)
    if jacobian is None:
        raise ValueError("jacobians are required for resolution='joint'")
    J = np.asarray(jacobian, dtype=float)
    L = Ad_lo_f @ J
    if spin:
        return J @ spin_prioritised(B.T @ L, rhs, L, a, spin, [])[0]
    return J @ min_norm(B.T @ L, rhs)


#: The law each individual-law resolution solves (:func:`finger_motion`'s modes).
INDIVIDUAL_MODES = {"contact": CONTACT, "fingertip": FINGERTIP, "joint": JOINT}
_RESOLUTION = {mode: name for name, mode in INDIVIDUAL_MODES.items()}
_EYE6 = np.eye(6)
_EYE6.setflags(write=False)


@cache
def _eyes(k: int) -> np.ndarray:
    """k identity 6×6 matrices (k × 6 × 6, read-only)."""
    eyes = np.tile(_EYE6, (k, 1, 1))
    eyes.setflags(write=False)
    return eyes


def finger_motion(
    geo_o: LocalGeometry,
    geo_f: LocalGeometry,
    psi: float,
    V_po: np.ndarray,
    J: np.ndarray,
    B: np.ndarray,
    mode: int,
    step_grad: np.ndarray,
    max_steer: float | None = None,
    room: tuple[np.ndarray, np.ndarray] | None = None,
    contact_rows: bool = False,
    spin: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, int, bool]:
    """One finger of the Coordinated Motion Generator (the module docstring's laws), at the
    local geometries of object and fingertip at the contact: V_pf (F_i), α̇_o, the contact
    rows Bᵀ Ad_{g_{l_o f}} where ``contact_rows``, the directions steered and whether the
    contact constraints hold.  ``mode``: ``CLOSED_FORM`` (eqs. 5–7 on a finger that
    realises any twist, α̇_o = ``step_grad`` = λ_i ℓ² ∇_i f), ``JOINT_SPACE``
    (:func:`joint_space_law` over the body Jacobian J, target M_o ``step_grad``) or an
    individual law's resolution (:data:`INDIVIDUAL_MODES`, eq. 4).  ``spin``: a soft finger's
    spin task (:func:`spin_prioritised`) in the joint-space law and the individual law's
    joint resolution.  Without it, the reference of the compiled
    :func:`motion.kernels.finger_motion`."""
    a = adjoint_inverse_apply_rp(geo_o.frame, geo_o.point, V_po)  # Ad_{g_{l_o o}} V_po
    R_f_lo, p_f = geo_f.frame @ R_psi3(psi), geo_f.point  # g_{f l_o}
    if mode == CLOSED_FORM:
        local = a.copy()  # Ṽ = a − T_i α̇_o (eq. 5)
        local[3:5] -= mat2.apply(rolling_block(geo_o, geo_f, psi), step_grad[0], step_grad[1])
        return adjoint_apply_rp(R_f_lo, p_f, local), step_grad, None, 2, True
    Ad_lo_f = adjoint_inverse_rp(R_f_lo, p_f)
    steer, met = 0, True
    if mode == JOINT_SPACE:
        theta_dot, steer, met = joint_space_law(
            Ad_lo_f @ J,
            a,
            B,
            rolling_rate_rows(geo_o, geo_f, psi),
            geo_o.metric @ step_grad,
            max_steer,
            room,
            spin,
        )
        V_pf = J @ theta_dot
    else:
        V_pf = individual_fingertip_twist(B, Ad_lo_f, a, _RESOLUTION[mode], J, spin)
    # The contact's resulting motion, from Montana's equations (eq. 10's α̇_o), under
    # V_{l_o l_f} = Ad_{g_{l_f l_o}}(Ṽ − a) in L_f (= contact_velocity(…, V_po, V_pf)).
    V_lolf = _lf_from_lo((Ad_lo_f @ V_pf - a).tolist(), psi)
    rate = np.array(montana_rates(geo_o, geo_f, psi, V_lolf)[1])
    return V_pf, rate, B.T @ Ad_lo_f if contact_rows else None, steer, met


def _lf_from_lo(d, psi: float) -> list[float]:
    """A twist (v, ω) in L_o written in L_f: both parts rotated by R_ψ³ (g_{l_f l_o} = (R_ψ³, 0))."""
    c, s = math.cos(psi), math.sin(psi)
    d0, d1, d2, d3, d4, d5 = d
    return [c * d0 - s * d1, -s * d0 - c * d1, -d2, c * d3 - s * d4, -s * d3 - c * d4, -d5]


class CoordinatedMotionGenerator:
    """Fingertip twists V_pf_i^d (body, F_i) for a desired object body twist V_po (O).

    Parameters
    ----------
    object_surface, fingertip_surfaces : contact geometry.
    quality : QualityFunction, optional — default eq. (8) for two fingers, otherwise σ_min
        of the grasp map for this generator's contact ``model`` with moments divided by
        the object's length scale (``GraspMapQuality(object_surface, model,
        characteristic_length(object_surface))``: the ball's radius, …).
    law : "coordinated" or "individual".
    lam : λ_i of eq. (7), one per finger or one for all (1/s); negative minimises f.
    model : contact model "sf" (the paper's) or "pcwf" (or "fp") of eq. (4).
    resolution : redundancy resolution of the individual law ("fingertip" default;
        "rolling" is the least-rolling law, the coordinated law's reference).
    length : ℓ (m) of the gradient's metric, ∇f = ℓ² (M_oᵀM_o)⁻¹ ∂fᵀ: the metric of the
        object surface scaled to unit length, so that λ is a rate (1/s) at any object
        size.  Default 1: the paper's unit ball (and a quality in m², eq. 8); pass the
        object's length scale for a dimensionless quality (σ_min of the grasp map), whose
        plain metric gradient grows as 1/ℓ² (docs/motion.md, "Units of λ∇f").
    max_steer : trust region (rad/s) on the joint rates that steering adds on a finger
        with fewer than 6 joints (:func:`joint_space_law`); None: unbounded, the paper's law.
    joint_limits : per finger (lower, upper) joint range limits (rad), or None; with
        ``max_steer``, the steering also stops short of them (:func:`limit_scale`) at the
        joint positions last given in :attr:`joint_positions`.
    compiled : each finger by the compiled kernel (default) or by the reference formulas
        of :func:`finger_motion` (the same results to rounding).  Fingers with the spin
        task always take the reference formulas.
    spin_task : with ``model="pcwf"``, the spin of a soft-finger contact as a task: on a
        finger with fewer than 6 joints (its Jacobian given) under the joint-space law or
        the individual law's ``"joint"`` resolution, no relative spin about the contact
        normal as far as the joints allow after the contact rows (:func:`spin_prioritised`;
        docs/motion.md, "Soft fingers on fewer than 6 joints").

    Notes
    -----
    On fingers with fewer than 6 joints (their Jacobians passed to
    :meth:`fingertip_twists`) the soft-finger model leaves a 4-joint finger no rolling
    freedom: use ``model="pcwf"`` in the controller there (docs/motion.md), with
    ``spin_task`` where the contacts are soft fingers.
    """

    def __init__(
        self,
        object_surface: Surface,
        fingertip_surfaces: Sequence[Surface],
        quality: QualityFunction | None = None,
        law: str = "coordinated",
        lam: float | Sequence[float] = 0.1,
        model: str = "sf",
        resolution: str = "fingertip",
        length: float = 1.0,
        max_steer: float | None = None,
        joint_limits: Sequence[tuple[np.ndarray, np.ndarray]] | None = None,
        compiled: bool = True,
        spin_task: bool = False,
    ):
        if law not in LAWS:
            raise ValueError(f"law must be one of {LAWS}, got {law!r}")
        if resolution not in RESOLUTIONS:
            raise ValueError(f"resolution must be one of {RESOLUTIONS}, got {resolution!r}")
        self.object_surface = object_surface
        self.fingertip_surfaces = list(fingertip_surfaces)
        k = len(self.fingertip_surfaces)
        if k == 0:
            raise ValueError("fingertip_surfaces must not be empty")
        rates = np.full(k, float(lam)) if np.ndim(lam) == 0 else np.asarray(lam, dtype=float)  # type: ignore[arg-type]
        if rates.shape != (k,) or not np.all(np.isfinite(rates)):
            raise ValueError(f"lam must be a finite number or {k} numbers")
        if not (math.isfinite(length) and length > 0.0):
            raise ValueError(f"length must be a positive length in m, got {length!r}")
        if max_steer is not None and not (math.isfinite(max_steer) and max_steer > 0.0):
            raise ValueError(
                f"max_steer must be a positive rate in rad/s or None, got {max_steer!r}"
            )
        self.lam = rates
        #: λ_i ℓ²: the step of eq. (7) on the quality's plain metric gradient.
        self.step = rates * length * length
        self.max_steer = max_steer
        if joint_limits is not None and len(joint_limits) != k:
            raise ValueError(f"joint_limits has {len(joint_limits)} entries, expected {k}")
        self.joint_limits = (
            None
            if joint_limits is None
            else [
                (np.asarray(lo, dtype=float), np.asarray(hi, dtype=float))
                for lo, hi in joint_limits
            ]
        )
        #: The fingers' joint positions (rad) at the current tick, for ``joint_limits``:
        #: set by the caller before :meth:`fingertip_twists` (None: no limit damper).
        self.joint_positions: Sequence[np.ndarray] | None = None
        if spin_task and model != "pcwf":
            raise ValueError(
                f"spin_task needs model='pcwf' (the spin as a task after the point-contact "
                f"rows), got model={model!r}"
            )
        #: The spin task of soft-finger contacts on fingers with fewer than 6 joints.
        self.spin_task = bool(spin_task)
        self.B = wrench_basis(model)
        if quality is None:
            quality = (
                ContactDistanceQuality(object_surface)
                if k == 2
                else GraspMapQuality(
                    object_surface, model=model, length=characteristic_length(object_surface)
                )
            )
        self.quality = quality
        self.law = law
        self.model = model
        self.resolution = resolution
        #: Each finger by the compiled kernel (motion.kernels.finger_motion), else by the
        #: reference formulas (:func:`finger_motion`): the same law.
        self.compiled = bool(compiled)
        #: (what, finger) already reported by a RuntimeWarning (each is given once).
        self.warned: set[tuple[str, int]] = set()
        #: (object, *fingertips): the surfaces whose PackedContacts :meth:`_geometry` reads.
        self._surfaces: tuple[Surface, ...] = (object_surface, *self.fingertip_surfaces)
        #: :meth:`_plan` per (Jacobian shapes, law, resolution).
        self._plans: dict[tuple, tuple[list[int], list[range], list[bool]]] = {}

    def fingertip_twists(
        self,
        V_po,
        contacts: Sequence[ContactCoordinates],
        jacobians: Sequence[np.ndarray | None] | None = None,
    ) -> CoordinatedMotion:
        """V_pf_i^d for the object body twist V_po; a finger whose body Jacobian (6 × n_i)
        is given with n_i < 6 gets the joint-space law (:func:`joint_space_law`) and its
        contact rows in ``CoordinatedMotion.contact_rows``.  ValueError naming the finger
        where no joint velocities meet its contact constraints."""
        V_po = np.asarray(V_po, dtype=float)
        if V_po.shape != (6,) or not all(map(math.isfinite, V_po.tolist())):
            raise ValueError("V_po must be a finite 6-vector")
        k = len(self.fingertip_surfaces)
        if len(contacts) != k:
            raise ValueError(f"contacts has {len(contacts)} entries, expected {k}")
        if jacobians is not None and len(jacobians) != k:
            raise ValueError(f"jacobians has {len(jacobians)} entries, expected {k}")
        coordinated = self.law == "coordinated"
        Js = (
            [None] * k
            if jacobians is None
            else [None if J is None else np.asarray(J, float) for J in jacobians]
        )
        modes, groups, few = self._plan(
            tuple(None if J is None else J.shape for J in Js), coordinated
        )
        max_steer = self.max_steer if coordinated else None
        # The joint room only feeds the steering's limit damper.
        rooms = [None] * k if max_steer is None else [self._room(i, J) for i, J in enumerate(Js)]
        geos_o, geos_f, psis = self._geometry(contacts)
        quality_fn = self.quality
        alphas = CheckedAlphas([c.alpha_o for c in contacts])  # checked by ContactCoordinates
        # f and ∇f from the geometry stacked for the fingers where f is on this object surface.
        at = (
            geos_o
            if quality_fn.surface is self.object_surface
            else np.array([quality_fn.surface.local(a).packed for a in alphas])
        )
        evaluate = None
        if coordinated:
            quality, grads = quality_fn.packed_gradients(alphas, at)
            step_grads = self.step[:, None] * grads  # λ_i ℓ² ∇_i f
        else:  # the individual law moves no finger by f: evaluated where it is read
            evaluate = partial(quality_fn.packed_value, alphas, at)
            step_grads = np.zeros((k, 2))
        spins = [
            self.spin_task and f and mode in (JOINT_SPACE, JOINT) for f, mode in zip(few, modes)
        ]
        if self.compiled and not any(spins):
            twists, rates, rows, freedom, met = self._compiled_fingers(
                V_po, geos_o, geos_f, psis, Js, modes, groups, few, step_grads, max_steer, rooms
            )
        else:
            fingers = [
                finger_motion(
                    self.object_surface.local(eta.alpha_o),
                    fin.local(eta.alpha_f),
                    eta.psi,
                    V_po,
                    _EYE6 if J is None else J,
                    self.B,
                    mode,
                    step_grad,
                    max_steer,
                    room,
                    f,
                    spin,
                )
                for fin, eta, J, mode, step_grad, room, f, spin in zip(
                    self.fingertip_surfaces, contacts, Js, modes, step_grads, rooms, few, spins
                )
            ]
            twists, rates, rows, freedom, met = (list(column) for column in zip(*fingers))
        if JOINT_SPACE in modes:
            self._warn_joint_space(modes, Js, freedom, met, coordinated)
        contact_rows = rows if any(r is not None for r in rows) else None
        if evaluate is not None:
            return DeferredQualityMotion(twists, rates, evaluate, contact_rows)
        return CoordinatedMotion(
            fingertip_twists=twists,
            alpha_o_dot=rates,
            quality=quality,
            contact_rows=contact_rows,
            rolling_freedom=freedom,
        )

    def _warn_joint_space(self, modes, Js, freedom, met, coordinated: bool) -> None:
        """Report (once each) a joint-space finger whose contact constraints fail, or that
        has no rolling freedom left for the coordinated law."""
        for i, (mode, J, steer, ok) in enumerate(zip(modes, Js, freedom, met)):
            if mode != JOINT_SPACE:
                continue
            if not ok:
                self._warn_once(
                    ("unmet", i),
                    f"finger {i}: its contact constraints cannot be met at this "
                    f"configuration (a singular one?); its joint rates meet them in least squares",
                )
            if coordinated and steer == 0:
                hint = (
                    " (use model='pcwf': a soft finger's no-spin row takes the last freedom)"
                    if self.model == "sf"
                    else " (the spin task takes the last freedom)"
                    if self.spin_task
                    else ""
                )
                self._warn_once(
                    ("no rolling", i),
                    f"finger {i}: the {self.model!r} contact constraints "
                    f"leave its {6 if J is None else J.shape[1]} joints no rolling freedom; the "
                    f"coordinated law follows the individual law on it{hint}",
                )

    def _plan(self, shapes: tuple, coordinated: bool) -> tuple[list[int], list[range], list[bool]]:
        """(law of each finger, groups of fingers whose Jacobians have one shape — one
        kernel call each —, whether each has fewer than 6 joints) for the Jacobian
        ``shapes`` (None: none given); worked out once per shapes and law."""
        key = (shapes, coordinated, self.resolution)
        plan = self._plans.get(key)
        if plan is None:
            for i, shape in enumerate(shapes):
                if shape is not None and (len(shape) != 2 or shape[0] != 6):
                    raise ValueError(f"jacobians[{i}] must be a (6, n) array, got shape {shape}")
            joints = [None if shape is None else shape[1] for shape in shapes]
            k = len(shapes)
            plan = self._plans[key] = (
                [self._mode(i, n, coordinated) for i, n in enumerate(joints)],
                [range(k)] if len(set(shapes)) == 1 else [range(i, i + 1) for i in range(k)],
                [n is not None and n < 6 for n in joints],
            )
        return plan

    def _mode(self, finger: int, joints: int | None, coordinated: bool) -> int:
        """The law of ``finger`` (:func:`finger_motion`'s mode) with ``joints`` joints (None:
        no Jacobian given); ValueError where the finger cannot follow it."""
        few_joints = joints is not None and joints < 6
        if coordinated and not few_joints:
            return CLOSED_FORM
        if coordinated or self.resolution == "rolling":
            n, rows = 6 if joints is None else joints, self.B.shape[1]
            if n < rows:
                raise ValueError(
                    f"finger {finger}: its {n} joints cannot meet the {rows} {self.model!r} contact "
                    f"constraints (rolling without slip) for a general object motion; use a contact model "
                    f"with fewer constraints (model='pcwf': 3) or a finger with more joints"
                )
            return JOINT_SPACE
        if self.resolution == "joint" and joints is None:
            raise ValueError("jacobians are required for resolution='joint'")
        return INDIVIDUAL_MODES[self.resolution]

    def _geometry(self, contacts) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(object geometries, fingertip geometries, ψ) at the contacts, packed (k × 22, k × 22,
        k): a :class:`motion.contact_kinematics.PackedContacts` of these surfaces brings
        them, else they are looked up (``Surface.local``)."""
        if type(contacts) is PackedContacts:
            surfaces = contacts.surfaces
            if surfaces is not self._surfaces and surfaces == self._surfaces:
                self._surfaces = surfaces  # the same surfaces: compared once
            if surfaces is self._surfaces:
                return contacts.geos_o, contacts.geos_f, contacts.psis
        return (
            np.array([self.object_surface.local(c.alpha_o).packed for c in contacts]),
            np.array(
                [tip.local(c.alpha_f).packed for tip, c in zip(self.fingertip_surfaces, contacts)]
            ),
            np.array([c.psi for c in contacts], dtype=float),
        )

    def _compiled_fingers(
        self, V_po, geos_o, geos_f, psis, Js, modes, groups, few, step_grads, max_steer, rooms
    ) -> tuple[list, list, list, list, list]:
        """:func:`finger_motion`'s results by the compiled kernel, one call per group of
        :meth:`_plan`, as columns: (V_pf, α̇_o, contact rows, directions steered, whether
        the contact constraints hold), one entry per finger."""
        m = self.B.shape[1]
        twists: list = []
        rates: list = []
        rows: list = []
        steered: list = []
        met: list = []
        for group in groups:
            first, stop = group.start, group.stop
            size = stop - first
            has_rows = few[first]
            no_room = rooms[first] is None
            V_pf, rate = np.empty((size, 6)), np.empty((size, 2))
            Cs = np.empty((size, m if has_rows else 0, 6))
            steer, ok = np.empty(size, np.int64), np.empty(size, np.bool_)
            none = np.empty((size, 0))  # no joint room: no limit damper
            bad = kernels.fingers_motion(
                geos_o[first:stop],
                geos_f[first:stop],
                psis[first:stop],
                V_po,
                _eyes(size)  # the closed form reads no Jacobian
                if modes[first] == CLOSED_FORM
                else np.array([_EYE6 if Js[i] is None else Js[i] for i in group]),
                self.B,
                modes[first],
                np.ascontiguousarray(step_grads[first:stop]),
                -1.0 if max_steer is None else max_steer,
                none if no_room else np.array([rooms[i][0] for i in group]),
                none if no_room else np.array([rooms[i][1] for i in group]),
                LIMIT_MARGIN,
                LIMIT_HORIZON,
                RTOL,
                V_pf,
                rate,
                Cs,
                steer,
                ok,
            )
            if bad >= 0:
                raise ValueError(
                    f"finger {first + bad}: K_f + K~_o is singular: the surfaces osculate "
                    f"(e.g. plane on plane)"
                )
            twists += list(V_pf)
            rates += list(rate)
            rows += list(Cs) if has_rows else [None] * size
            steered += steer.tolist()
            met += ok.tolist()
        return twists, rates, rows, steered, met

    def _room(self, finger: int, J: np.ndarray | None) -> tuple[np.ndarray, np.ndarray] | None:
        """(θ − lower, upper − θ) of ``finger`` (body Jacobian J) where its limits and
        positions are known (none without J)."""
        if J is None or self.joint_limits is None or self.joint_positions is None:
            return None
        lower, upper = self.joint_limits[finger]
        theta = np.asarray(self.joint_positions[finger], dtype=float)
        if theta.shape != lower.shape or theta.shape != upper.shape:
            raise ValueError(
                f"finger {finger}: joint_positions has shape {theta.shape}, its joint_limits "
                f"{lower.shape} and {upper.shape}"
            )
        if J.shape[1] != theta.size:
            raise ValueError(
                f"finger {finger}: joint_positions has {theta.size} joints, its jacobian {J.shape[1]}"
            )
        return theta - lower, upper - theta

    def _warn_once(self, key: tuple[str, int], message: str) -> None:
        """A RuntimeWarning the first time ``key`` (what, finger) occurs, not every tick."""
        if key not in self.warned:
            self.warned.add(key)
            warnings.warn(message, RuntimeWarning, stacklevel=4)
