"""Grasp quality functions f(α_o) of eq. (6) and their gradients for eq. (7).

The gradient used by the Coordinated Motion Generator is the one of the object's metric:
∇_i f = (J_iᵀ J_i)⁻¹ (∂f/∂α_{o_i})ᵀ = (M_iᵀ M_i)⁻¹ (∂f/∂α_{o_i})ᵀ, which for an orthogonal
chart is eq. (8)'s M_{o_i}⁻² (∂f/∂α_{o_i})ᵀ; then df/dt = Σ_i λ_i ‖M_i ∇_i f‖² ≥ 0.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Callable, Sequence

import numpy as np

from motion.contact_kinematics import wrench_basis
from motion.rigid import hat
from motion.surfaces import Surface


def _alphas(alphas) -> list[np.ndarray]:
    out = [np.asarray(a, dtype=float) for a in alphas]
    if not out or any(a.shape != (2,) or not np.all(np.isfinite(a)) for a in out):
        raise ValueError("alphas must be a non-empty list of finite (u, v) pairs")
    return out


class QualityFunction(ABC):
    """f : R^{2k} → R on the object contact coordinates (eq. 6); larger is better."""

    def __init__(self, surface: Surface):
        if not isinstance(surface, Surface):
            raise ValueError("surface must be a motion.surfaces.Surface")
        self.surface = surface

    @abstractmethod
    def value(self, alphas: Sequence[np.ndarray]) -> float:
        """f(α_{o_1}, …, α_{o_k})."""

    @abstractmethod
    def partials(self, alphas: Sequence[np.ndarray]) -> list[np.ndarray]:
        """∂f/∂α_{o_i} for every contact i."""

    def gradient(self, alphas: Sequence[np.ndarray]) -> list[np.ndarray]:
        """∇_i f = (M_iᵀM_i)⁻¹ (∂f/∂α_{o_i})ᵀ (eq. 8, any chart)."""
        alphas = _alphas(alphas)
        out = []
        for a, d in zip(alphas, self.partials(alphas)):
            M = self.surface.metric(a)
            out.append(np.linalg.solve(M.T @ M, d))
        return out


class ContactDistanceQuality(QualityFunction):
    """Eq. (8): f(p_1, p_2) = ‖p_2 − p_1‖², p_i = c_o(α_{o_i}) in the object frame;
    maximal (4ρ² on a ball of radius ρ) for an antipodal grasp."""

    def value(self, alphas):
        a1, a2 = self._pair(alphas)
        d = self.surface.point(a2) - self.surface.point(a1)
        return float(d @ d)

    def partials(self, alphas):
        """∂f/∂α_1 = −2(p_2 − p_1)ᵀ ∂c/∂α_1, ∂f/∂α_2 = −2(p_1 − p_2)ᵀ ∂c/∂α_2 (eq. 8)."""
        a1, a2 = self._pair(alphas)
        d = self.surface.point(a2) - self.surface.point(a1)
        return [-2.0 * self.surface.jacobian(a1).T @ d, 2.0 * self.surface.jacobian(a2).T @ d]

    @staticmethod
    def _pair(alphas):
        alphas = _alphas(alphas)
        if len(alphas) != 2:
            raise ValueError(f"ContactDistanceQuality needs exactly 2 contacts, got {len(alphas)}")
        return alphas


class CallableQuality(QualityFunction):
    """Any user function f(list of α_{o_i}) → float; partials by central differences."""

    def __init__(self, surface: Surface, func: Callable[[list[np.ndarray]], float], step: float = 1e-6):
        super().__init__(surface)
        if not callable(func):
            raise ValueError("func must be callable")
        if not step > 0.0:
            raise ValueError("step must be positive")
        self.func = func
        self.step = float(step)

    def value(self, alphas):
        return float(self.func(_alphas(alphas)))

    def partials(self, alphas):
        alphas = _alphas(alphas)
        out = []
        for i in range(len(alphas)):
            d = np.zeros(2)
            for j in range(2):
                plus = [a.copy() for a in alphas]
                minus = [a.copy() for a in alphas]
                plus[i][j] += self.step
                minus[i][j] -= self.step
                d[j] = (self.func(plus) - self.func(minus)) / (2.0 * self.step)
            out.append(d)
        return out


def grasp_map(surface: Surface, alphas: Sequence[np.ndarray], model: str = "sf",
              length: float = 1.0) -> np.ndarray:
    """G(α_o) = [G_1 … G_k], G_i = Ad^T_{g_{oc_i}⁻¹} B_i (MLS eq. 5.14, conventions.md), with
    the contact frames' z along the inward normal and moment rows divided by ``length``
    (so forces and moments/length share units).  Its singular values do not depend on the
    choice of the contact frames' tangent axes."""
    B = wrench_basis(model)
    blocks = []
    for a in _alphas(alphas):
        E = surface.gauss_frame(a)
        R = np.column_stack([E[:, 0], -E[:, 1], -E[:, 2]])
        p = surface.point(a)
        W = np.zeros((6, 6))
        W[:3, :3] = R
        W[3:, :3] = hat(p) @ R / length
        W[3:, 3:] = R / length
        blocks.append(W @ B)
    return np.hstack(blocks)


class GraspMapQuality(CallableQuality):
    """k-finger quality: the smallest singular value σ_min of the (moment-scaled) grasp map
    G(α_o) — the distance of the grasp to losing the ability to resist some wrench (Li &
    Sastry 1988).  Partials by central differences (σ_min is smooth where it is simple)."""

    def __init__(self, surface: Surface, model: str = "sf", length: float = 1.0, step: float = 1e-6):
        if not length > 0.0:
            raise ValueError("length must be positive")
        self.model = model
        self.length = float(length)
        super().__init__(surface, self._sigma_min, step)

    def _sigma_min(self, alphas):
        return float(np.linalg.svd(grasp_map(self.surface, alphas, self.model, self.length),
                                   compute_uv=False)[-1])
