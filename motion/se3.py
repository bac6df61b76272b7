"""Unchecked SE(3) and SO(3) kernels for the control loop's hot paths (MLS Ch. 2).

Callers pass float arrays of the right shape (or the float sequences named below); no
input is checked here.  :mod:`motion.rigid` is the checked public interface built on
these kernels; use it everywhere outside a per-tick inner loop.  Conventions:
docs/conventions.md (twists ξ = (v, ω), Ad_g = [[R, p̂R], [0, R]]).
"""

from __future__ import annotations

import math

import numpy as np

from grasp_forces.contact import hat
from motion.se3_kernels import exp_twist

__all__ = [
    "adjoint_apply",
    "adjoint_apply_rp",
    "adjoint_inverse_apply",
    "adjoint_inverse_apply_rp",
    "adjoint_inverse_rp",
    "cross",
    "cross3",
    "dot3",
    "exp_se3",
    "exp_so3",
    "hat",
    "log_se3",
    "log_so3",
    "rodrigues_coefficients",
]

_I3 = np.eye(3)
_I3.setflags(write=False)


def dot3(a, b) -> float:
    """a · b for two 3-sequences, in floats."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross3(a, b) -> tuple[float, float, float]:
    """a × b for two 3-sequences, as a tuple of floats."""
    return a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]


def cross(a, b) -> np.ndarray:
    """a × b for 3-vectors as an array (numpy.cross is an order of magnitude slower on small arrays)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def rodrigues_coefficients(w) -> tuple[float, np.ndarray, np.ndarray, float, float, float]:
    """θ = |w|, ŵ, ŵ², and the coefficients a = sin θ/θ, b = (1 − cos θ)/θ²,
    c = (θ − sin θ)/θ³ of e^{ŵ} = I + aŵ + bŵ² and A(w) = I + bŵ + cŵ² (MLS eqs. 2.14,
    2.36; Taylor series below θ = 1e-8: no 0/0, second-order accuracy)."""
    theta = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    W = hat(w)
    W2 = W @ W
    if theta < 1e-8:
        return theta, W, W2, 1.0, 0.5, 1.0 / 6.0
    s, h = math.sin(theta), math.sin(0.5 * theta)
    # 1 − cos θ = 2 sin²(θ/2): no cancellation for small θ (b multiplies ŵ, of size θ).
    return theta, W, W2, s / theta, 2.0 * h * h / theta**2, (theta - s) / theta**3


def exp_so3(w) -> np.ndarray:
    """Rodrigues' formula e^{ŵ} (MLS eq. 2.14) for a float 3-vector w."""
    _, W, W2, a, b, _ = rodrigues_coefficients(w)
    return _I3 + a * W + b * W2


def log_so3(R) -> tuple[float, float, float]:
    """Rotation vector w with e^{ŵ} = R, |w| ≤ π (MLS Prop. 2.5), for R a 3×3 nested list
    of floats; returned as floats.

    With s = vee(R − Rᵀ) = 2 sin θ n and tr R = 1 + 2 cos θ, θ = atan2(‖s‖/2, (tr R − 1)/2)
    is accurate at every angle (acos loses half the digits near 0 and π). Away from π,
    w = θ s/‖s‖. Near π, s is tiny and carries little of the axis; there the symmetric
    part gives it: (R + Rᵀ)/2 − cos θ I = (1 − cos θ) n nᵀ, and s only its sign.
    """
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
    s0, s1, s2 = r21 - r12, r02 - r20, r10 - r01  # vee(R − Rᵀ)
    norm_s = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
    c = (r00 + r11 + r22 - 1.0) / 2.0
    theta = math.atan2(norm_s / 2.0, c)
    if c > -0.5:  # θ < 2π/3: s/‖s‖ is the axis to working precision
        f = 0.5 if norm_s == 0.0 else theta / norm_s
        return f * s0, f * s1, f * s2
    d = 1.0 - c
    B = [
        [(R[i][j] + R[j][i]) / 2.0 - (c if i == j else 0.0) for j in range(3)] for i in range(3)
    ]  # d n nᵀ
    k = max(range(3), key=lambda i: (B[i][i], -i))  # the first largest diagonal entry
    scale = math.sqrt(B[k][k] * d)  # d |n_k|
    axis = [B[i][k] / scale for i in range(3)]
    if axis[0] * s0 + axis[1] * s1 + axis[2] * s2 < 0.0:  # the sign of sin θ n
        axis = [-a for a in axis]
    return theta * axis[0], theta * axis[1], theta * axis[2]


def exp_se3(xi) -> np.ndarray:
    """e^{ξ̂} (MLS eq. 2.36) for a float 6-vector ξ = (v, ω): the compiled
    :func:`motion.se3_kernels.exp_twist`, with the bottom row (0, 0, 0, 1)."""
    return np.array([*exp_twist(*xi.tolist()), (0.0, 0.0, 0.0, 1.0)])


def log_se3(g: np.ndarray) -> np.ndarray:
    """Twist ξ with e^{ξ̂} = g (MLS Prop. 2.9) for a float 4×4 pose: ξ = (A(w)⁻¹ p, w) with
    the closed form A(w)⁻¹ = I − ŵ/2 + β ŵ², β = (1 − (θ/2) cot(θ/2))/θ², θ = |w| ≤ π."""
    rows = g.tolist()
    w0, w1, w2 = w = log_so3([r[:3] for r in rows[:3]])
    p0, p1, p2 = rows[0][3], rows[1][3], rows[2][3]
    t2 = w0 * w0 + w1 * w1 + w2 * w2
    if t2 < 1e-4:
        beta = 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0  # its series (θ < 0.01): no cancellation
    else:
        half = 0.5 * math.sqrt(t2)
        beta = (1.0 - half * math.cos(half) / math.sin(half)) / t2
    wp = cross3(w, (p0, p1, p2))  # ŵ p
    wwp = cross3(w, wp)  # ŵ² p
    return np.array(
        [
            p0 - 0.5 * wp[0] + beta * wwp[0],
            p1 - 0.5 * wp[1] + beta * wwp[1],
            p2 - 0.5 * wp[2] + beta * wwp[2],
            w0,
            w1,
            w2,
        ]
    )


def adjoint_apply_rp(R, p, xi) -> np.ndarray:
    """Ad_g ξ = (R v + p × R ω, R ω) for g = (R, p) given as its parts (MLS eq. 2.58)."""
    w = R @ xi[3:]
    out = np.empty(6)
    out[:3] = R @ xi[:3] + cross(p, w)
    out[3:] = w
    return out


def adjoint_apply(g, xi) -> np.ndarray:
    """Ad_g ξ for a 4×4 pose g, without forming Ad_g."""
    return adjoint_apply_rp(g[:3, :3], g[:3, 3], xi)


def adjoint_inverse_apply_rp(R, p, xi) -> np.ndarray:
    """Ad_{g⁻¹} ξ = (Rᵀ(v − p × ω), Rᵀ ω) for g = (R, p) given as its parts."""
    out = np.empty(6)
    out[:3] = (xi[:3] - cross(p, xi[3:])) @ R
    out[3:] = xi[3:] @ R
    return out


def adjoint_inverse_apply(g, xi) -> np.ndarray:
    """Ad_{g⁻¹} ξ for a 4×4 pose g, without forming a matrix."""
    return adjoint_inverse_apply_rp(g[:3, :3], g[:3, 3], xi)


def adjoint_inverse_rp(R, p) -> np.ndarray:
    """Ad_{g⁻¹} = [[Rᵀ, −Rᵀ p̂], [0, Rᵀ]] for g = (R, p) (= Ad of g's inverse)."""
    A = np.zeros((6, 6))
    Rt = R.T
    A[:3, :3] = Rt
    A[:3, 3:] = -Rt @ hat(p)
    A[3:, 3:] = Rt
    return A
