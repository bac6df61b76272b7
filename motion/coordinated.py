"""Coordinated Motion Generator (Section 2): desired object twist → fingertip twists.

Per contact i, with a = Ad_{g_{l_o o}} V_po (the object's twist at the contact, in L_o)
and Ṽ = Ad_{g_{l_o f}} V_pf (corrected eq. 3, notes §1):

* individual joint control law, eq. (4): Bᵀ Ṽ = Bᵀ a, its redundancy resolved by a
  minimum norm — of Ṽ in L_o (``resolution="contact"``), of the fingertip body twist
  V_pf in F_i (``"fingertip"``), or of the joint velocities (``"joint"``, needs the
  finger's body Jacobian).  Only the last two let the grasp degrade in Example 2.1
  (notes §3): "the fingers tend to minimize their own motion".
* coordinated law, eqs. (5)–(7): α̇_{o_i} = λ_i ∇_i f(α_o), Ṽ = a − T_i(η_i) α̇_{o_i}.

Both keep rolling without slip: the relative contact velocity has zero translation
(and zero spin for SF).  The fingertip twist is V_pf = Ad_{g_{f l_o}} Ṽ.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from motion.contact_kinematics import (contact_velocity, finger_to_object_contact, montana,
                                       object_contact_frame, rolling_operator, wrench_basis)
from motion.quality import ContactDistanceQuality, GraspMapQuality, QualityFunction, characteristic_length
from motion.rigid import _adjoint_apply, _adjoint_inverse_apply, adjoint, inverse
from motion.surfaces import Surface
from motion.types import ContactCoordinates, CoordinatedMotion

LAWS = ("coordinated", "individual")
RESOLUTIONS = ("contact", "fingertip", "joint")


def object_twist_at_contact(obj: Surface, eta: ContactCoordinates, V_po) -> np.ndarray:
    """a = Ad_{g_{l_o o}} V_po: the object body twist written in L_o (eq. 3)."""
    return _adjoint_inverse_apply(object_contact_frame(obj, eta), np.asarray(V_po, dtype=float))


def coordinated_local_twist(a, T, alpha_o_dot) -> np.ndarray:
    """Ṽ_{pf_i} = Ad_{g_{l_o o}} V_po − T_i α̇_{o_i} (eq. 5, corrected T_i)."""
    return np.asarray(a) - T @ np.asarray(alpha_o_dot)


def individual_fingertip_twist(B, Ad_lo_f, a, resolution: str, jacobian=None) -> np.ndarray:
    """V_pf solving eq. (4), Bᵀ Ad_{g_{l_o f}} V_pf = Bᵀ a, by minimum norm in the chosen space."""
    rhs = B.T @ a
    if resolution == "contact":
        return np.linalg.solve(Ad_lo_f, B @ rhs)
    if resolution == "fingertip":
        return np.linalg.pinv(B.T @ Ad_lo_f) @ rhs
    if jacobian is None:
        raise ValueError("jacobians are required for resolution='joint'")
    J = np.asarray(jacobian, dtype=float)
    return J @ (np.linalg.pinv(B.T @ Ad_lo_f @ J) @ rhs)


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
    resolution : redundancy resolution of the individual law ("fingertip" default).
    """

    def __init__(self, object_surface: Surface, fingertip_surfaces: Sequence[Surface],
                 quality: QualityFunction | None = None, law: str = "coordinated",
                 lam: float | Sequence[float] = 0.1, model: str = "sf", resolution: str = "fingertip"):
        if law not in LAWS:
            raise ValueError(f"law must be one of {LAWS}, got {law!r}")
        if resolution not in RESOLUTIONS:
            raise ValueError(f"resolution must be one of {RESOLUTIONS}, got {resolution!r}")
        self.object_surface = object_surface
        self.fingertip_surfaces = list(fingertip_surfaces)
        k = len(self.fingertip_surfaces)
        if k == 0:
            raise ValueError("fingertip_surfaces must not be empty")
        lam = np.full(k, float(lam)) if np.ndim(lam) == 0 else np.asarray(lam, dtype=float)
        if lam.shape != (k,) or not np.all(np.isfinite(lam)):
            raise ValueError(f"lam must be a finite number or {k} numbers")
        self.lam = lam
        self.B = wrench_basis(model)
        if quality is None:
            quality = (ContactDistanceQuality(object_surface) if k == 2 else
                       GraspMapQuality(object_surface, model=model, length=characteristic_length(object_surface)))
        self.quality = quality
        self.law = law
        self.model = model
        self.resolution = resolution

    def fingertip_twists(self, V_po, contacts: Sequence[ContactCoordinates],
                         jacobians=None) -> CoordinatedMotion:
        V_po = np.asarray(V_po, dtype=float)
        if V_po.shape != (6,) or not np.all(np.isfinite(V_po)):
            raise ValueError("V_po must be a finite 6-vector")
        if len(contacts) != len(self.fingertip_surfaces):
            raise ValueError(f"contacts has {len(contacts)} entries, expected {len(self.fingertip_surfaces)}")
        obj = self.object_surface
        alphas = [c.alpha_o for c in contacts]
        if self.law == "coordinated":
            quality, grads = self.quality.value_and_gradient(alphas)
        else:
            quality, grads = self.quality.value(alphas), None
        twists, rates = [], []
        for i, (fin, eta) in enumerate(zip(self.fingertip_surfaces, contacts)):
            a = object_twist_at_contact(obj, eta, V_po)
            g_f_lo = finger_to_object_contact(fin, eta)
            if self.law == "coordinated":
                a_dot = self.lam[i] * grads[i]
                V_pf = _adjoint_apply(g_f_lo, coordinated_local_twist(a, rolling_operator(obj, fin, eta), a_dot))
            else:
                J = None if jacobians is None else jacobians[i]
                V_pf = individual_fingertip_twist(self.B, adjoint(inverse(g_f_lo)), a, self.resolution, J)
                # The contact's resulting motion, from Montana's equations (eq. 10's α̇_o).
                a_dot = montana(obj, fin, eta, contact_velocity(obj, fin, eta, V_po, V_pf))[1]
            twists.append(V_pf)
            rates.append(a_dot)
        return CoordinatedMotion(fingertip_twists=twists, alpha_o_dot=rates, quality=quality)
