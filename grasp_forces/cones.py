"""Friction cones: membership margins and their second-order-cone form.

The cones are those of docs/conventions.md. Each friction cone is written as a
standard second-order cone by a linear map S_i (MLS §5.2, eq. 12 of the paper):

* PCWF: S_i x_i = (μ f_n, f_t1, f_t2) ∈ SOC³ ⇔ ‖f_t‖ ≤ μ f_n;
* SF:   S_i x_i = (μ f_n, f_t1, f_t2, μ m_n / μ_t) ∈ SOC⁴
        ⇔ (f_t1² + f_t2²)/μ² + m_n²/μ_t² ≤ f_n²;
* FP:   f_n ≥ 0 (a non-negative orthant, not an SOC).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from grasp_forces.contact import Contact


def soc_map(contact: Contact) -> np.ndarray:
    """S_i with S_i x_i in the standard second-order cone (empty for ``"fp"``)."""
    model = contact.model
    if model == "fp":
        return np.zeros((0, 1))
    mu = contact.mu
    if model == "pcwf":
        return np.array([[0.0, 0.0, mu], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    return np.array(
        [
            [0.0, 0.0, mu, 0.0],
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, contact.spin_scale],
        ]
    )


def signed_cone_distance(f_n: float, tangential: float, mu: float, norm: float) -> float:
    """Signed Euclidean distance of (v, f_n), ‖v‖ = ``tangential``, to the cone ‖v‖ ≤ μ f_n (N).

    Inside: the distance to the cone's surface, (μ f_n − ‖v‖)/√(1 + μ²) (``norm`` = √(1 + μ²)).
    Outside: minus the distance to the cone — (‖v‖ − μ f_n)/√(1 + μ²) to the nearest
    generator, or ‖(v, f_n)‖ to the apex where the point lies in the polar cone
    μ‖v‖ ≤ −f_n (closed-form second-order-cone projection; docs/grasp_forces.md,
    "Cone distance").
    """
    if mu * tangential <= -f_n:  # the polar cone: the nearest point of the cone is its apex
        return -math.sqrt(f_n * f_n + tangential * tangential)
    return (mu * f_n - tangential) / norm


class ConeMargins:
    """Vectorised signed distances of x inside each contact's cone (N); negative outside.

    For PCWF the margin is the signed Euclidean distance of (f_t, f_n) to the cone
    (:func:`signed_cone_distance`); for SF the same after scaling the spin moment to
    force units (μ m_n/μ_t), which makes the elliptic cone a circular one; for FP it is
    f_n. An actuator limit f_max adds f_max − f_n. Built once per grasp, so evaluating it
    costs a few array operations.
    """

    def __init__(self, contacts: Sequence[Contact], offsets: np.ndarray):
        k = len(contacts)
        self.pad = pad = int(offsets[-1])  # index of an appended zero, for missing components
        self.normal = np.empty(k, dtype=int)
        self.tangential = np.full((k, 3), pad, dtype=int)
        self.tangential_scale = np.zeros((k, 3))
        self.slope = np.ones(k)
        self.norm = np.ones(k)
        self.f_max = np.full(k, np.inf)
        for i, (offset, contact) in enumerate(zip(offsets, contacts)):
            self.normal[i] = offset + contact.contact_model.normal_index
            if contact.f_max is not None:
                self.f_max[i] = contact.f_max
            if contact.model == "fp":
                continue
            self.slope[i] = contact.mu
            self.norm[i] = math.sqrt(1.0 + contact.mu**2)
            self.tangential[i, :2] = (offset, offset + 1)
            self.tangential_scale[i, :2] = 1.0
            if contact.model == "sf":
                self.tangential[i, 2] = offset + 3
                self.tangential_scale[i, 2] = contact.spin_scale
        for array in (
            self.normal,
            self.tangential,
            self.tangential_scale,
            self.slope,
            self.norm,
            self.f_max,
        ):
            array.setflags(write=False)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        padded = np.append(x, 0.0)
        f_n = padded[self.normal]
        tangential = np.sqrt(((padded[self.tangential] * self.tangential_scale) ** 2).sum(axis=1))
        margin = (self.slope * f_n - tangential) / self.norm
        polar = (
            self.slope * tangential <= -f_n
        )  # nearest cone point is the apex (signed_cone_distance)
        margin = np.where(polar, -np.sqrt(f_n * f_n + tangential * tangential), margin)
        return np.minimum(margin, self.f_max - f_n)
