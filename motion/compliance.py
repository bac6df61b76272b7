"""Compliance Motion Controller (Section 4, eq. 22).

Fingertip wrenches are those the finger applies to the object, written in the fingertip
frame F_i with moments about its origin (docs/motion.md).  The gain K_ci (6×6, symmetric)
maps the wrench error to a fingertip body-twist correction, in (m/s)/N and (rad/s)/(N·m).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from motion.contact_kinematics import wrench_basis
from motion.coordinated import SPIN_DAMPING
from motion.lstsq import prioritised_lstsq
from motion.rigid import cross, hat
from motion.surfaces import Surface
from motion.types import ContactCoordinates


def fingertip_wrench(finger: Surface, eta: ContactCoordinates, x, model: str) -> np.ndarray:
    """F_i^d = Ad^T_{g_{f c}⁻¹} B_i x_i with g_{f c} = g_{f l_f} (Section 4; docs/motion.md, "Section 4's fingertip wrench"): the
    contact-frame force x_i as a wrench in F_i."""
    B = wrench_basis(model)
    x = np.asarray(x, dtype=float)
    if x.shape != (B.shape[1],):
        raise ValueError(f"x must have {B.shape[1]} components for model {model!r}, got {x.shape}")
    return basis_fingertip_wrench(finger, eta, x, B)


def basis_fingertip_wrench(
    finger: Surface, eta: ContactCoordinates, x: np.ndarray, B: np.ndarray
) -> np.ndarray:
    """:func:`fingertip_wrench` with the model's basis B resolved and x of its size."""
    # Ad^T_{g⁻¹} (f, τ) = (R f, p × R f + R τ) for g = g_{f l_f} = (R, p).
    geo = finger.local(eta.alpha_f)
    w = B @ x
    f = geo.frame @ w[:3]
    return np.concatenate([f, cross(geo.point, f) + geo.frame @ w[3:]])


def section5_gain(k_normal: float = 0.02) -> np.ndarray:
    """The paper's Section 5 compliance: `K_ci[2][2]` = k (the z_f, i.e. normal, entry of a
    flat fingertip, 0-based), all other entries zero."""
    K = np.zeros((6, 6))
    K[2, 2] = k_normal
    return K


def spin_twist(point, normal) -> np.ndarray:
    """ξ = (p × n, n) in F_i: the unit twist of a rotation about the contact normal n (z_c,
    the direction the finger pushes) through the contact point p, both in F_i.  ξᵀF is
    the spin moment m_n = n·(τ − p × f) of a wrench F = (f, τ) in F_i (docs/motion.md,
    "Soft fingers on fewer than 6 joints")."""
    p, n = np.asarray(point, dtype=float), np.asarray(normal, dtype=float)
    return np.concatenate([cross(p, n), n])


def spin_joint_twist(jacobian, point, normal, damping: float = SPIN_DAMPING) -> np.ndarray:
    """ζ in F_i: the fingertip twist nearest ξ = :func:`spin_twist` (a unit rotation about
    the contact normal n through the contact point p, both in F_i) that a finger's joints
    (body Jacobian J, 6 × n) make while keeping the contact point still, in damped least
    squares: ζ = J Z y, y = argmin ‖J Z y − ξ‖² + damping² ‖y‖², Z the joint directions
    that leave the contact point's velocity v + ω × p at zero (docs/motion.md, "Soft
    fingers on fewer than 6 joints").  ξ itself where the joints realise it, and it fades
    out (at most 1/(2 damping) of joint speed) where the joints lose that rotation."""
    J = np.asarray(jacobian, dtype=float)
    p, n = np.asarray(point, dtype=float), np.asarray(normal, dtype=float)
    rows = np.hstack([np.eye(3), -hat(p)])  # the contact point's velocity v − p × ω
    JZ = J @ prioritised_lstsq([(rows @ J, np.zeros(3))], J.shape[1])[1]
    gram = JZ.T @ JZ + damping * damping * np.eye(JZ.shape[1])
    return JZ @ np.linalg.solve(gram, JZ.T @ spin_twist(p, n))


def torsional_twist(xi, zeta, k_t: float, F_d, F_m) -> np.ndarray:
    """k_t ζ ξᵀ (F_i^d − F_i^m): eq. (22)'s correction on the spin moment alone, with ξ from
    :func:`spin_twist` (so that ξᵀF = m_n) and ζ from :func:`spin_joint_twist` — a relative
    spin rate of up to k_t (m_n^d − m_n^m) about the contact normal, which raises m_n where
    it is below the desired one, as far as the joints can turn the fingertip so."""
    error = float(
        np.asarray(xi, dtype=float) @ (np.asarray(F_d, dtype=float) - np.asarray(F_m, dtype=float))
    )
    return (k_t * error) * np.asarray(zeta, dtype=float)


def compliant_twist(V_d, K_c, F_d, F_m) -> np.ndarray:
    """V_pf_i = V_pf_i^d + K_ci (F_i^d − F_i^m) (eq. 22)."""
    return np.asarray(V_d, dtype=float) + K_c @ (
        np.asarray(F_d, dtype=float) - np.asarray(F_m, dtype=float)
    )


class ComplianceMotionController:
    """Eq. (22) for every finger.  ``gains``: one 6×6 symmetric K_ci per finger, or one
    for all.  A finger without a measured wrench gets V_pf_i^d unchanged.

    ``torsional``: the torsional gain k_t ((rad/s)/(N·m)) of soft-finger contacts: a finger
    whose (ξ_i, ζ_i) (:func:`spin_twist`, :func:`spin_joint_twist`) are in
    :attr:`spin_axes` at the tick also gets :func:`torsional_twist`, i.e. eq. (22) with
    K_ci + k_t ζ_i ξ_iᵀ (docs/motion.md, "Soft fingers on fewer than 6 joints").  None
    (default): no torsional term."""

    def __init__(self, gains: np.ndarray | Sequence[np.ndarray], torsional: float | None = None):
        g = np.asarray(gains, dtype=float)
        g = g[None] if g.ndim == 2 else g
        if g.ndim != 3 or g.shape[1:] != (6, 6) or not np.all(np.isfinite(g)):
            raise ValueError("gains must be a 6x6 matrix or a list of 6x6 matrices")
        if not np.allclose(g, np.transpose(g, (0, 2, 1))):
            raise ValueError("gains must be symmetric (Section 4)")
        if torsional is not None and not (np.isfinite(torsional) and torsional >= 0.0):
            raise ValueError(
                f"torsional must be a non-negative gain in (rad/s)/(N·m), got {torsional!r}"
            )
        self.gains = g
        self.torsional = torsional
        #: Per finger (ξ_i, ζ_i) (6-vectors in F_i: :func:`spin_twist`, :func:`spin_joint_twist`)
        #: or None at the current tick: set by the caller before :meth:`twists` (None: no
        #: torsional term).
        self.spin_axes: Sequence[tuple[np.ndarray, np.ndarray] | None] | None = None
        self._diagonals: tuple[np.ndarray | None, np.ndarray | None] = (None, None)

    def diagonals(self) -> np.ndarray | None:
        """The gains' diagonals (n × 6) where every K_ci is diagonal (then K e = diag(K) ⊙ e),
        else None; worked out once per ``gains`` array."""
        of, diagonals = self._diagonals
        if of is not self.gains:
            g = self.gains
            diagonals = (
                np.ascontiguousarray(np.diagonal(g, axis1=1, axis2=2))
                if np.array_equal(g, g * np.eye(6))
                else None
            )
            self._diagonals = (g, diagonals)
        return diagonals

    def twists(self, desired_twists, desired_wrenches, measured_wrenches) -> list[np.ndarray]:
        k = len(desired_twists)
        gains = self.gains
        if len(gains) not in (1, k):
            raise ValueError(f"gains has {len(gains)} matrices for {k} fingers")
        diagonals = self.diagonals()
        one = len(gains) == 1
        out = []
        for i, (V, F_d, F_m) in enumerate(zip(desired_twists, desired_wrenches, measured_wrenches)):
            V = np.asarray(V, dtype=float)
            if F_m is None:
                out.append(V.copy())
            elif diagonals is not None:  # K e = diag(K) ⊙ e: eq. (22) without the 6×6 product
                error = np.asarray(F_d, dtype=float) - np.asarray(F_m, dtype=float)
                out.append(V + diagonals[0 if one else i] * error)
            else:
                out.append(compliant_twist(V, gains[0 if one else i], F_d, F_m))
        axes = self.spin_axes
        if self.torsional is not None and axes is not None:
            if len(axes) != k:
                raise ValueError(f"spin_axes has {len(axes)} entries for {k} fingers")
            for i, (axis, F_d, F_m) in enumerate(zip(axes, desired_wrenches, measured_wrenches)):
                if axis is not None and F_m is not None:
                    out[i] = out[i] + torsional_twist(*axis, self.torsional, F_d, F_m)
        return out
