"""Grasp quality functions f(α_o) of eq. (6) and their gradients for eq. (7).

The gradient used by the Coordinated Motion Generator is the one of the object's metric:
∇_i f = (J_iᵀ J_i)⁻¹ (∂f/∂α_{o_i})ᵀ = (M_iᵀ M_i)⁻¹ (∂f/∂α_{o_i})ᵀ, which for an orthogonal
chart is eq. (8)'s M_{o_i}⁻² (∂f/∂α_{o_i})ᵀ; then df/dt = Σ_i λ_i ‖M_i ∇_i f‖² ≥ 0.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Callable, Sequence

import numpy as np

from grasp_forces import Contact, Grasp
from grasp_forces.contact import MODELS

from motion.rigid import cross
from motion.surfaces import Cylinder, Ellipsoid, Sphere, Surface

_FLIP = np.array([1.0, -1.0, -1.0])


def _alphas(alphas) -> list[np.ndarray]:
    if type(alphas) is _Checked:
        return alphas
    out = _Checked(np.asarray(a, dtype=float) for a in alphas)
    if not out or any(a.shape != (2,) or not np.isfinite(a).all() for a in out):
        raise ValueError("alphas must be a non-empty list of finite (u, v) pairs")
    return out


class _Checked(list):
    """A list of α already checked by _alphas (internal: avoids re-checking per call)."""


def _checked(alphas) -> bool:
    return type(alphas) is _Checked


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
        return self._metric_gradient(alphas, self.partials(alphas))

    def value_and_gradient(self, alphas: Sequence[np.ndarray]) -> tuple[float, list[np.ndarray]]:
        """(f, ∇f) together; subclasses that share work between the two override it."""
        return self.value(alphas), self.gradient(alphas)

    def _metric_gradient(self, alphas, partials) -> list[np.ndarray]:
        out = []
        for a, d in zip(alphas, partials):
            M = self.surface.local(a).metric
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


def characteristic_length(surface: Surface) -> float:
    """The object's length scale (m) for commensurate forces and moments: the radius of a
    Sphere or Cylinder, the radius (abc)^(1/3) of the equal-volume ball of an Ellipsoid."""
    if isinstance(surface, (Sphere, Cylinder)):
        return float(surface.radius)
    if isinstance(surface, Ellipsoid):
        return float(np.prod(surface.axes) ** (1.0 / 3.0))
    raise ValueError(f"no characteristic length for {surface!r}: pass a quality function or its length")


def grasp_contacts(surface: Surface, alphas: Sequence[np.ndarray], model: str = "sf") -> list[Contact]:
    """grasp_forces Contacts at the object points c_o(α_{o_i}), normal −z (inward), first
    tangent the Gauss frame's x; so the contact frames are [x, −y, −z] of the Gauss frames.
    μ and μ_t are placeholders: the grasp map does not depend on them."""
    out = []
    for a in alphas if _checked(alphas) else _alphas(alphas):
        geo = surface.local(a)
        out.append(Contact(geo.point, -geo.frame[:, 2], mu=1.0, model=model,
                           torsional_mu=1.0 if model == "sf" else None, tangent=geo.frame[:, 0]))
    return out


def grasp_map(surface: Surface, alphas: Sequence[np.ndarray], model: str = "sf",
              length: float = 1.0) -> np.ndarray:
    """G(α_o) = [G_1 … G_k] of ``grasp_forces.Grasp`` (MLS eq. 5.14, conventions.md) at the
    contacts of :func:`grasp_contacts`, moment rows divided by ``length`` (so forces and
    moments/length share units).  Its singular values do not depend on the choice of the
    contact frames' tangent axes."""
    G = Grasp(grasp_contacts(surface, alphas, model)).grasp_map()
    G[3:] /= length
    return G


class GraspMapQuality(CallableQuality):
    """k-finger quality: the smallest singular value σ_min of the moment-scaled grasp map
    G(α_o) — the distance of the grasp to losing the ability to resist some wrench (Li &
    Sastry 1988).  ``length`` (m) divides the moment rows; pass the object's scale
    (:func:`characteristic_length`), else moments dominate σ_min on a hand-sized object.

    Partials are analytic, ∂σ_min/∂α = uᵀ (∂G/∂α) v with (u, v) the singular pair of
    σ_min (where σ_min is simple); ∂G/∂α follows from the surface's metric, curvature and
    torsion (the derivatives of the Gauss frame).  ``step`` is kept for compatibility and
    only used by :meth:`numerical_partials`."""

    def __init__(self, surface: Surface, model: str = "sf", length: float = 1.0, step: float = 1e-6):
        if not length > 0.0:
            raise ValueError("length must be positive")
        if model not in MODELS:
            raise ValueError(f"model must be one of {tuple(MODELS)}, got {model!r}")
        self.model = model
        self.length = float(length)
        super().__init__(surface, self._sigma_min, step)

    def _sigma_min(self, alphas):
        return float(np.linalg.svd(grasp_map(self.surface, alphas, self.model, self.length),
                                   compute_uv=False)[-1])

    def numerical_partials(self, alphas):
        """Central-difference partials (the CallableQuality ones), for checks."""
        return super().partials(alphas)

    def _value_and_partials(self, alphas):
        alphas = _alphas(alphas)
        contacts = grasp_contacts(self.surface, alphas, self.model)
        grasp = Grasp(contacts)
        G = grasp.grasp_map()
        G[3:] /= self.length
        U, s, Vt = np.linalg.svd(G, full_matrices=False)
        u, v = U[:, -1], Vt[-1]
        u_f, u_m = u[:3], u[3:] / self.length
        B = MODELS[self.model].basis
        Bf, Bm = B[:3], B[3:]
        partials = []
        for a, c, sl in zip(alphas, contacts, grasp.slices()):
            geo = self.surface.local(a)
            E = geo.frame                                    # Gauss frame [x y z]
            KM = geo.curvature @ geo.metric                  # [x y]ᵀ ∂z/∂α
            TM = geo.torsion @ geo.metric                    # yᵀ ∂x/∂α
            c_alpha = E[:, :2] @ geo.metric                  # [c_u c_v]
            vf, vm = Bf @ v[sl], Bm @ v[sl]
            # c.frame = [x, −y, −z] = E S, S = diag(1, −1, −1): ∂(E S)/∂α_j = E D_j S with D_j
            # the skew coefficients of ∂[x y z]/∂α_j in [x y z] (Gauss-frame derivatives).
            sf, sm = vf * _FLIP, vm * _FLIP
            fR = c.frame @ vf                                # the contact's force R B_f v_i
            d = np.empty(2)
            for j in range(2):
                D = np.array([[0.0, -TM[j], KM[0, j]], [TM[j], 0.0, KM[1, j]], [-KM[0, j], -KM[1, j], 0.0]])
                df = E @ (D @ sf)
                dm = cross(c_alpha[:, j], fR) + cross(c.position, df) + E @ (D @ sm)
                d[j] = u_f @ df + u_m @ dm
            partials.append(d)
        return float(s[-1]), partials

    def value_and_partials(self, alphas):
        """(σ_min, ∂σ_min/∂α_{o_i}) from one grasp map and one SVD."""
        return self._value_and_partials(alphas)

    def partials(self, alphas):
        return self._value_and_partials(alphas)[1]

    def value_and_gradient(self, alphas):
        f, partials = self._value_and_partials(alphas)
        return f, self._metric_gradient(_alphas(alphas), partials)
