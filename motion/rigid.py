"""Rigid-body motion in the conventions of docs/conventions.md (MLS Ch. 2).

Poses are 4×4 homogeneous matrices g = [[R, p], [0, 1]]; twists are ξ = (v, ω);
wrenches are F = (f, τ).
"""

from __future__ import annotations

import math

import numpy as np

_EPS = 1e-12
_I3 = np.eye(3)
_I3.setflags(write=False)
_DIAG_TOL = 1e-6 + 1e-5          # |c_i·c_i − 1| of a rotation's columns (np.allclose's atol + rtol)
_ROW_TOL_1 = 1e-8 + 1e-5         # |g_44 − 1|


def _vector(x, n: int, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be a finite vector of length {n}, got shape {a.shape}")
    return a


def check_pose(g, name: str = "g") -> np.ndarray:
    """Return g as a float 4×4 array after checking it is a homogeneous rigid transform."""
    a = np.asarray(g, dtype=float)
    if a.shape != (4, 4) or not np.isfinite(a).all():
        raise ValueError(f"{name} must be a finite 4x4 homogeneous matrix, got shape {a.shape}")
    (r00, r01, r02, _), (r10, r11, r12, _), (r20, r21, r22, _), (l0, l1, l2, l3) = a.tolist()
    c0, c1, c2 = (r00, r10, r20), (r01, r11, r21), (r02, r12, r22)
    # The tolerances of np.allclose(RᵀR, I, atol=1e-6) and np.allclose(last row, e_4), in closed form.
    ortho = (abs(_dot3(c0, c0) - 1.0) <= _DIAG_TOL and abs(_dot3(c1, c1) - 1.0) <= _DIAG_TOL
             and abs(_dot3(c2, c2) - 1.0) <= _DIAG_TOL and abs(_dot3(c0, c1)) <= 1e-6
             and abs(_dot3(c0, c2)) <= 1e-6 and abs(_dot3(c1, c2)) <= 1e-6)
    if not ortho or _dot3(c0, _cross3(c1, c2)) < 0.0:
        raise ValueError(f"{name} must have a rotation (orthonormal, det +1) in its upper-left block")
    if not (abs(l0) <= 1e-8 and abs(l1) <= 1e-8 and abs(l2) <= 1e-8 and abs(l3 - 1.0) <= _ROW_TOL_1):
        raise ValueError(f"{name} must have last row (0, 0, 0, 1)")
    return a


def _dot3(a, b) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a, b) -> np.ndarray:
    """a × b for 3-vectors (numpy.cross is an order of magnitude slower on small arrays)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _hat(w) -> np.ndarray:
    """ŵ without input checks (internal hot path; callers pass a float 3-vector)."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def hat(w) -> np.ndarray:
    """ŵ, the skew matrix with ŵ x = w × x (MLS eq. 2.4)."""
    return _hat(_vector(w, 3, "w"))


def vee(W) -> np.ndarray:
    """Inverse of :func:`hat`: the vector of a skew 3×3 matrix."""
    W = np.asarray(W, dtype=float)
    if W.shape != (3, 3):
        raise ValueError(f"W must be 3x3, got shape {W.shape}")
    return np.array([W[2, 1], W[0, 2], W[1, 0]])


def twist_hat(xi) -> np.ndarray:
    """ξ̂ ∈ se(3) for ξ = (v, ω) (MLS eq. 2.30)."""
    xi = _vector(xi, 6, "xi")
    X = np.zeros((4, 4))
    X[:3, :3] = hat(xi[3:])
    X[:3, 3] = xi[:3]
    return X


def twist_vee(X) -> np.ndarray:
    """Inverse of :func:`twist_hat`."""
    X = np.asarray(X, dtype=float)
    if X.shape != (4, 4):
        raise ValueError(f"X must be 4x4, got shape {X.shape}")
    return np.concatenate([X[:3, 3], vee(X[:3, :3])])


def pose(R=None, p=None) -> np.ndarray:
    """The homogeneous matrix of (R, p); missing parts default to identity / zero."""
    g = np.eye(4)
    if R is not None:
        R = np.asarray(R, dtype=float)
        if R.shape != (3, 3):
            raise ValueError(f"R must be 3x3, got shape {R.shape}")
        g[:3, :3] = R
    if p is not None:
        g[:3, 3] = _vector(p, 3, "p")
    return g


def inverse(g) -> np.ndarray:
    """g⁻¹ = (Rᵀ, −Rᵀp) (MLS eq. 2.23)."""
    g = np.asarray(g, dtype=float)
    out = np.zeros((4, 4))
    Rt = g[:3, :3].T
    out[:3, :3] = Rt
    out[:3, 3] = -Rt @ g[:3, 3]
    out[3, 3] = 1.0
    return out


def _rodrigues_coefficients(w) -> tuple[float, np.ndarray, np.ndarray, float, float, float]:
    """θ = |w|, ŵ, ŵ², and the coefficients a = sin θ/θ, b = (1 − cos θ)/θ²,
    c = (θ − sin θ)/θ³ of e^{ŵ} = I + aŵ + bŵ² and A(w) = I + bŵ + cŵ² (Taylor series
    below θ = 1e-8: no 0/0, second-order accuracy)."""
    theta = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    W = _hat(w)
    W2 = W @ W
    if theta < 1e-8:
        return theta, W, W2, 1.0, 0.5, 1.0 / 6.0
    s, h = math.sin(theta), math.sin(0.5 * theta)
    # 1 − cos θ = 2 sin²(θ/2): no cancellation for small θ (b multiplies ŵ, of size θ).
    return theta, W, W2, s / theta, 2.0 * h * h / theta**2, (theta - s) / theta**3


def _exp_so3(w) -> np.ndarray:
    _, W, W2, a, b, _ = _rodrigues_coefficients(w)
    return _I3 + a * W + b * W2


def exp_so3(w) -> np.ndarray:
    """Rodrigues' formula e^{ŵ} for the rotation vector w (MLS eq. 2.14)."""
    return _exp_so3(_vector(w, 3, "w"))


def log_so3(R) -> np.ndarray:
    """Rotation vector w with e^{ŵ} = R, |w| ≤ π (MLS Prop. 2.5)."""
    R = np.asarray(R, dtype=float)
    if R.shape != (3, 3):
        raise ValueError(f"R must be 3x3, got shape {R.shape}")
    return np.array(_log_so3(R.tolist()))


def _log_so3(R) -> tuple[float, float, float]:
    """:func:`log_so3` of a 3×3 nested list, in floats (internal)."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
    s0, s1, s2 = r21 - r12, r02 - r20, r10 - r01                    # vee(R − Rᵀ)
    c = min(max((r00 + r11 + r22 - 1.0) / 2.0, -1.0), 1.0)
    theta = math.acos(c)
    if theta < 1e-8:
        return s0 / 2.0, s1 / 2.0, s2 / 2.0
    if math.pi - theta < 1e-6:
        # Near π the skew part vanishes; take the axis from R + I = 2 w wᵀ.
        B = [[(r + (i == j)) / 2.0 for j, r in enumerate(row)] for i, row in enumerate(R)]
        k = max(range(3), key=lambda i: (B[i][i], -i))                # the first largest diagonal entry
        scale = math.sqrt(B[k][k])
        axis = [B[i][k] / scale for i in range(3)]
        # Fix the sign of the axis with the (small) skew part.
        if axis[0] * s0 + axis[1] * s1 + axis[2] * s2 < 0.0:
            axis = [-a for a in axis]
        return theta * axis[0], theta * axis[1], theta * axis[2]
    f = theta / (2.0 * math.sin(theta))
    return f * s0, f * s1, f * s2


def _exp_se3(xi) -> np.ndarray:
    """e^{ξ̂} without input checks (internal hot path; xi a float 6-vector), in floats:
    R = I + aŵ + bŵ², p = (I + bŵ + cŵ²) v with ŵ² = wwᵀ − θ²I (coefficients as
    :func:`_rodrigues_coefficients`)."""
    v0, v1, v2, w0, w1, w2 = xi.tolist()
    t2 = w0 * w0 + w1 * w1 + w2 * w2
    theta = math.sqrt(t2)
    if theta < 1e-8:
        a, b, c = 1.0, 0.5, 1.0 / 6.0
    else:
        s, h = math.sin(theta), math.sin(0.5 * theta)
        a, b, c = s / theta, 2.0 * h * h / t2, (theta - s) / (theta * t2)
    u0, u1, u2 = w1 * v2 - w2 * v1, w2 * v0 - w0 * v2, w0 * v1 - w1 * v0          # ŵ v
    q0, q1, q2 = w1 * u2 - w2 * u1, w2 * u0 - w0 * u2, w0 * u1 - w1 * u0          # ŵ² v
    bw01, bw02, bw12 = b * w0 * w1, b * w0 * w2, b * w1 * w2
    return np.array([[1.0 + b * (w0 * w0 - t2), bw01 - a * w2, bw02 + a * w1, v0 + b * u0 + c * q0],
                     [bw01 + a * w2, 1.0 + b * (w1 * w1 - t2), bw12 - a * w0, v1 + b * u1 + c * q1],
                     [bw02 - a * w1, bw12 + a * w0, 1.0 + b * (w2 * w2 - t2), v2 + b * u2 + c * q2],
                     [0.0, 0.0, 0.0, 1.0]])


def exp_se3(xi) -> np.ndarray:
    """e^{ξ̂} for the twist ξ = (v, ω) (MLS eq. 2.36)."""
    return _exp_se3(_vector(xi, 6, "xi"))


def log_se3(g) -> np.ndarray:
    """Twist ξ with e^{ξ̂} = g, rotation angle ≤ π (MLS Prop. 2.9)."""
    g = np.asarray(g, dtype=float)
    if g.shape != (4, 4):
        raise ValueError(f"g must be 4x4, got shape {g.shape}")
    return _log_se3(g)


def _log_se3(g: np.ndarray) -> np.ndarray:
    """:func:`log_se3` of a float 4×4 array (internal): ξ = (A(w)⁻¹ p, w) with the closed form
    A(w)⁻¹ = I − ŵ/2 + β ŵ², β = (1 − (θ/2) cot(θ/2))/θ², θ = |w| ≤ π (MLS eq. 2.36's A)."""
    rows = g.tolist()
    w0, w1, w2 = w = _log_so3([r[:3] for r in rows[:3]])
    p0, p1, p2 = rows[0][3], rows[1][3], rows[2][3]
    t2 = w0 * w0 + w1 * w1 + w2 * w2
    if t2 < 1e-4:
        beta = 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0   # its series (θ < 0.01): no cancellation
    else:
        half = 0.5 * math.sqrt(t2)
        beta = (1.0 - half * math.cos(half) / math.sin(half)) / t2
    wp = _cross3(w, (p0, p1, p2))                        # ŵ p
    wwp = _cross3(w, wp)                                 # ŵ² p
    return np.array([p0 - 0.5 * wp[0] + beta * wwp[0], p1 - 0.5 * wp[1] + beta * wwp[1],
                     p2 - 0.5 * wp[2] + beta * wwp[2], w0, w1, w2])


def _cross3(a, b) -> tuple[float, float, float]:
    return a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]


def adjoint(g) -> np.ndarray:
    """Ad_g = [[R, p̂R], [0, R]], mapping twists (MLS eq. 2.58)."""
    g = np.asarray(g, dtype=float)
    R, p = g[:3, :3], g[:3, 3]
    A = np.zeros((6, 6))
    A[:3, :3] = R
    A[:3, 3:] = _hat(p) @ R
    A[3:, 3:] = R
    return A


def _adjoint_apply(g, xi) -> np.ndarray:
    """Ad_g ξ = (R v + p × R ω, R ω) without forming Ad_g (internal hot path)."""
    return _adjoint_apply_rp(g[:3, :3], g[:3, 3], xi)


def _adjoint_apply_rp(R, p, xi) -> np.ndarray:
    """Ad_g ξ for g = (R, p) given as its parts."""
    w = R @ xi[3:]
    out = np.empty(6)
    out[:3] = R @ xi[:3] + cross(p, w)
    out[3:] = w
    return out


def _adjoint_inverse_apply(g, xi) -> np.ndarray:
    """Ad_{g⁻¹} ξ = (Rᵀ(v − p × ω), Rᵀ ω) without forming a matrix (internal hot path)."""
    return _adjoint_inverse_apply_rp(g[:3, :3], g[:3, 3], xi)


def _adjoint_inverse_apply_rp(R, p, xi) -> np.ndarray:
    """Ad_{g⁻¹} ξ for g = (R, p) given as its parts."""
    out = np.empty(6)
    out[:3] = (xi[:3] - cross(p, xi[3:])) @ R
    out[3:] = xi[3:] @ R
    return out


def _adjoint_inverse_rp(R, p) -> np.ndarray:
    """Ad_{g⁻¹} = [[Rᵀ, −Rᵀ p̂], [0, Rᵀ]] for g = (R, p) (= adjoint(inverse(g)))."""
    A = np.zeros((6, 6))
    Rt = R.T
    A[:3, :3] = Rt
    A[:3, 3:] = -Rt @ _hat(p)
    A[3:, 3:] = Rt
    return A


def wrench_transform(g_ba) -> np.ndarray:
    """Ad_{g_ba}ᵀ: maps a wrench written in frame b to frame a (MLS eq. 2.66)."""
    return adjoint(g_ba).T


def body_velocity(g, g_dot) -> np.ndarray:
    """V^b = (g⁻¹ ġ)^∨ (MLS eq. 2.49)."""
    return twist_vee(inverse(g) @ np.asarray(g_dot, dtype=float))


def spatial_velocity(g, g_dot) -> np.ndarray:
    """V^s = (ġ g⁻¹)^∨ (MLS eq. 2.51)."""
    return twist_vee(np.asarray(g_dot, dtype=float) @ inverse(g))


def relative_body_velocity(g_ab, V_a, V_b) -> np.ndarray:
    """Body velocity of b relative to a, V^b_{ab}, from the body velocities V_a = V^b_{pa}
    and V_b = V^b_{pb} of both frames relative to a common frame p:
    g_ab = g_pa⁻¹ g_pb ⇒ V^b_{ab} = V_b − Ad_{g_ab⁻¹} V_a (MLS Prop. 2.15)."""
    return _vector(V_b, 6, "V_b") - adjoint(inverse(g_ab)) @ _vector(V_a, 6, "V_a")
