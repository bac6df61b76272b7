"""Compiled (numba) SE(3) kernels of the Object Motion Generator's tick: the exponential
(:func:`exp_twist`, which :func:`motion.se3.exp_se3` calls) and the logarithm of
:mod:`motion.se3` and the target's feedback twist and wrench
(:func:`motion.object_motion.tracking_twist`, :func:`motion.object_motion.gravity_wrench`).

Each kernel computes the formulas of the Python function it names (the reference,
tested against it).  Compiled on first call and cached on disk (``cache=True``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def exp_twist(v0, v1, v2, w0, w1, w2):
    """The top three rows of e^{ξ̂} for ξ = (v, ω) (MLS eq. 2.36): R = I + aŵ + bŵ²,
    p = (I + bŵ + cŵ²) v with ŵ² = wwᵀ − θ²I, a = sin θ/θ, b = (1 − cos θ)/θ² (as
    2 sin²(θ/2)/θ², no cancellation), c = (θ − sin θ)/θ³; their series limits below θ = 1e-8."""
    t2 = w0 * w0 + w1 * w1 + w2 * w2
    theta = math.sqrt(t2)
    if theta < 1e-8:
        a, b, c = 1.0, 0.5, 1.0 / 6.0
    else:
        sn, h = math.sin(theta), math.sin(0.5 * theta)
        a, b, c = sn / theta, 2.0 * h * h / t2, (theta - sn) / (theta * t2)
    u0, u1, u2 = w1 * v2 - w2 * v1, w2 * v0 - w0 * v2, w0 * v1 - w1 * v0  # ŵ v
    q0, q1, q2 = w1 * u2 - w2 * u1, w2 * u0 - w0 * u2, w0 * u1 - w1 * u0  # ŵ² v
    bw01, bw02, bw12 = b * w0 * w1, b * w0 * w2, b * w1 * w2
    return (
        (1.0 + b * (w0 * w0 - t2), bw01 - a * w2, bw02 + a * w1, v0 + b * u0 + c * q0),
        (bw01 + a * w2, 1.0 + b * (w1 * w1 - t2), bw12 - a * w0, v1 + b * u1 + c * q1),
        (bw02 - a * w1, bw12 + a * w0, 1.0 + b * (w2 * w2 - t2), v2 + b * u2 + c * q2),
    )


@njit(cache=True)
def log_so3(R):
    """Rotation vector w with e^{ŵ} = R, |w| ≤ π (:func:`motion.se3.log_so3`, MLS Prop. 2.5):
    θ = atan2(‖s‖/2, (tr R − 1)/2) with s = vee(R − Rᵀ); near π the axis from the
    symmetric part, its sign from s."""
    s0, s1, s2 = R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]
    norm_s = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
    c = (R[0, 0] + R[1, 1] + R[2, 2] - 1.0) / 2.0
    theta = math.atan2(norm_s / 2.0, c)
    if c > -0.5:
        f = 0.5 if norm_s == 0.0 else theta / norm_s
        return f * s0, f * s1, f * s2
    d = 1.0 - c
    k = 0  # the first largest diagonal entry of (R + Rᵀ)/2 − cos θ I = d n nᵀ
    for i in range(1, 3):
        if R[i, i] - c > R[k, k] - c:
            k = i
    scale = math.sqrt((R[k, k] - c) * d)
    axis = np.empty(3)
    for i in range(3):
        axis[i] = ((R[i, k] + R[k, i]) / 2.0 - (c if i == k else 0.0)) / scale
    if axis[0] * s0 + axis[1] * s1 + axis[2] * s2 < 0.0:
        axis = -axis
    return theta * axis[0], theta * axis[1], theta * axis[2]


@njit(cache=True)
def log_se3(g, out):
    """ξ with e^{ξ̂} = g into ``out`` (:func:`motion.se3.log_se3`, MLS Prop. 2.9):
    ξ = (A(w)⁻¹ p, w), A(w)⁻¹ = I − ŵ/2 + β ŵ², β = (1 − (θ/2) cot(θ/2))/θ²."""
    w0, w1, w2 = log_so3(g)
    p0, p1, p2 = g[0, 3], g[1, 3], g[2, 3]
    t2 = w0 * w0 + w1 * w1 + w2 * w2
    if t2 < 1e-4:
        beta = 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0
    else:
        half = 0.5 * math.sqrt(t2)
        beta = (1.0 - half * math.cos(half) / math.sin(half)) / t2
    a0, a1, a2 = w1 * p2 - w2 * p1, w2 * p0 - w0 * p2, w0 * p1 - w1 * p0  # ŵ p
    b0, b1, b2 = w1 * a2 - w2 * a1, w2 * a0 - w0 * a2, w0 * a1 - w1 * a0  # ŵ² p
    out[0], out[1], out[2] = (
        p0 - 0.5 * a0 + beta * b0,
        p1 - 0.5 * a1 + beta * b1,
        p2 - 0.5 * a2 + beta * b2,
    )
    out[3], out[4], out[5] = w0, w1, w2


@njit(cache=True)
def object_target(g_po, g_op, g_d, V_d, gain, mass, com, gravity, task_wrench, twist, wrench):
    """The Object Motion Generator's twist and wrench: V_po^d = Ad_{g_e} V_d + k_p log(g_e)^∨,
    g_e = g_op g_d (:func:`motion.object_motion.tracking_twist`) into ``twist``, and
    F^d = (−m R_poᵀ g, com × (−m R_poᵀ g)) + the task wrench
    (:func:`motion.object_motion.gravity_wrench`) into ``wrench``."""
    g_e = np.empty((4, 4))
    for r in range(4):
        for c in range(4):
            g_e[r, c] = (
                g_op[r, 0] * g_d[0, c]
                + g_op[r, 1] * g_d[1, c]
                + g_op[r, 2] * g_d[2, c]
                + g_op[r, 3] * g_d[3, c]
            )
    log_se3(g_e, twist)
    w = np.empty(3)
    for i in range(3):
        w[i] = g_e[i, 0] * V_d[3] + g_e[i, 1] * V_d[4] + g_e[i, 2] * V_d[5]  # R ω
    p0, p1, p2 = g_e[0, 3], g_e[1, 3], g_e[2, 3]
    cross = (p1 * w[2] - p2 * w[1], p2 * w[0] - p0 * w[2], p0 * w[1] - p1 * w[0])
    for i in range(3):
        v = g_e[i, 0] * V_d[0] + g_e[i, 1] * V_d[1] + g_e[i, 2] * V_d[2] + cross[i]
        twist[i] = v + gain * twist[i]
        twist[3 + i] = w[i] + gain * twist[3 + i]
    f = np.empty(3)
    for j in range(3):
        f[j] = -mass * (g_po[0, j] * gravity[0] + g_po[1, j] * gravity[1] + g_po[2, j] * gravity[2])
    c0, c1, c2 = com[0], com[1], com[2]
    moment = (c1 * f[2] - c2 * f[1], c2 * f[0] - c0 * f[2], c0 * f[1] - c1 * f[0])
    for i in range(3):
        wrench[i] = f[i] + task_wrench[i]
        wrench[3 + i] = moment[i] + task_wrench[3 + i]


@njit(cache=True)
def pose_inverse(g, out):
    """g⁻¹ = (Rᵀ, −Rᵀp) into ``out`` (4×4; :func:`motion.rigid.inverse`, MLS eq. 2.23)."""
    for i in range(3):
        for j in range(3):
            out[i, j] = g[j, i]
        out[i, 3] = -(g[0, i] * g[0, 3] + g[1, i] * g[1, 3] + g[2, i] * g[2, 3])
        out[3, i] = 0.0
    out[3, 3] = 1.0
