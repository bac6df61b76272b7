"""Object Motion Generator (Figure 1): desired object pose, body twist and wrench from a task.

A task is a reference pose g_d(t) with its body velocity V_d(t).  The commanded object
body twist adds feedback on the sensed pose g_po: with the error g_e = g_po⁻¹ g_d,
V_po^d = Ad_{g_e} V_d + k_p log(g_e)^∨ (the body twist that follows g_d and decays the
error at rate k_p).  The desired wrench F^d (object frame, moment about its origin) is
the one the fingers must apply: gravity compensation plus a task wrench.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from bisect import bisect_right
from collections.abc import Sequence
from itertools import pairwise

import numpy as np
from numba import njit

from motion import se3
from motion.rigid import check_pose, inverse, log_se3
from motion.se3 import cross
from motion.se3_kernels import exp_twist, object_target
from motion.types import ObjectTarget

GRAVITY = np.array([0.0, 0.0, -9.81])


def quintic(tau: float) -> tuple[float, float]:
    """s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ on [0, 1] and ds/dτ: zero velocity and acceleration at both ends."""
    tau = min(max(tau, 0.0), 1.0)
    return 10 * tau**3 - 15 * tau**4 + 6 * tau**5, 30 * tau**2 - 60 * tau**3 + 30 * tau**4


def gravity_wrench(R_po, mass: float, com=(0.0, 0.0, 0.0), gravity=GRAVITY) -> np.ndarray:
    """F^d cancelling the weight (conventions.md, eq. 11): force −m g written in O,
    moment com × force about the origin of O."""
    f = -mass * np.asarray(R_po).T @ np.asarray(gravity, dtype=float)
    return np.concatenate([f, cross(np.asarray(com, dtype=float), f)])


def tracking_twist(g_po, g_d, V_d, gain: float, g_op=None) -> np.ndarray:
    """V_po^d = Ad_{g_e} V_d + k_p log(g_e)^∨, g_e = g_po⁻¹ g_d (``g_op``: g_po⁻¹, where the
    caller has it already)."""
    g_e = (inverse(g_po) if g_op is None else g_op) @ g_d
    return se3.adjoint_apply(g_e, np.asarray(V_d, dtype=float)) + gain * se3.log_se3(g_e)


class ObjectMotionGenerator(ABC):
    """Common part of the task generators: feedback, wrench and the start pose.

    ``start_pose`` None takes the first sensed pose as the start (kept in ``self.start_pose``).
    ``gain`` k_p (1/s), ``mass`` (kg), ``com`` (centre of mass in O), ``gravity`` (in P),
    ``task_wrench`` (extra wrench on the object, in O).
    """

    def __init__(
        self,
        start_pose=None,
        gain: float = 1.0,
        mass: float = 0.0,
        com=(0.0, 0.0, 0.0),
        gravity=GRAVITY,
        task_wrench=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        t0: float = 0.0,
    ):
        self.start_pose = None if start_pose is None else check_pose(start_pose, "start_pose")
        if not np.isfinite(gain) or gain < 0.0:
            raise ValueError(f"gain must be non-negative, got {gain}")
        if not np.isfinite(mass) or mass < 0.0:
            raise ValueError(f"mass must be non-negative, got {mass}")
        self.gain, self.mass, self.t0 = float(gain), float(mass), float(t0)
        self.com = np.asarray(com, dtype=float)
        self.gravity = np.asarray(gravity, dtype=float)
        self.task_wrench = np.asarray(task_wrench, dtype=float)
        if self.com.shape != (3,) or self.gravity.shape != (3,) or self.task_wrench.shape != (6,):
            raise ValueError("com and gravity must be 3-vectors, task_wrench a 6-vector")

    @abstractmethod
    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(g_d(t), V_d(t)): reference pose (P) and its body velocity (O)."""

    def target(self, t: float, g_po, g_op=None) -> ObjectTarget:
        """The target at time t (s) for the sensed pose g_po; ``g_op`` = g_po⁻¹ where the
        caller has it, and then g_po is taken as already checked (a SensedState's)."""
        if g_op is None:
            g_po = check_pose(g_po, "g_po")
            g_op = inverse(g_po)
        if self.start_pose is None:
            self.start_pose = g_po.copy()
        g_d, V_d = self.reference(float(t) - self.t0)
        g_d, V_d = np.asarray(g_d, dtype=float), np.asarray(V_d, dtype=float)
        if g_d.shape != (4, 4) or V_d.shape != (6,):
            raise ValueError(
                f"reference() must give a 4×4 pose and a 6-vector, got {g_d.shape}, {V_d.shape}"
            )
        # tracking_twist and gravity_wrench + the task wrench, in one compiled call.
        twist, wrench = np.empty(6), np.empty(6)
        object_target(
            g_po,
            g_op,
            g_d,
            V_d,
            self.gain,
            self.mass,
            self.com,
            self.gravity,
            self.task_wrench,
            twist,
            wrench,
        )
        return ObjectTarget(pose=g_d, twist=twist, wrench=wrench)


class StraightLineMotion(ObjectMotionGenerator):
    """Translation by ``displacement`` (palm frame, m) in ``duration`` s with the quintic
    profile, orientation fixed — the paper's Section 5 task (100 mm along z)."""

    def __init__(self, displacement, duration: float, **kwargs):
        super().__init__(**kwargs)
        self.displacement = np.asarray(displacement, dtype=float)
        if self.displacement.shape != (3,) or not np.all(np.isfinite(self.displacement)):
            raise ValueError("displacement must be a finite 3-vector")
        if not duration > 0.0:
            raise ValueError(f"duration must be positive, got {duration}")
        self.duration = float(duration)

    def reference(self, t):
        s, ds = quintic(t / self.duration)
        assert self.start_pose is not None, (
            "target() sets the start pose before the first reference"
        )
        g = self.start_pose.copy()
        d0, d1, d2 = self.displacement.tolist()
        g[0, 3] += s * d0
        g[1, 3] += s * d1
        g[2, 3] += s * d2
        ds = ds / self.duration if 0.0 <= t <= self.duration else 0.0
        (r00, r01, r02, _), (r10, r11, r12, _), (r20, r21, r22, _), _ = g.tolist()
        # Body velocity: Rᵀ d ds (the orientation is fixed).
        return g, np.array(
            [
                (r00 * d0 + r10 * d1 + r20 * d2) * ds,
                (r01 * d0 + r11 * d1 + r21 * d2) * ds,
                (r02 * d0 + r12 * d1 + r22 * d2) * ds,
                0.0,
                0.0,
                0.0,
            ]
        )


class ScrewMotion(ObjectMotionGenerator):
    """Constant body twist ξ: g_d(t) = g_0 e^{ξ̂ t} (Example 2.1: ξ = (0, ρ, 0, 0, 0, 1))."""

    def __init__(self, twist, **kwargs):
        super().__init__(**kwargs)
        self.twist = np.asarray(twist, dtype=float)
        if self.twist.shape != (6,) or not np.all(np.isfinite(self.twist)):
            raise ValueError("twist must be a finite 6-vector")

    def reference(self, t):
        return self.start_pose @ se3.exp_se3(self.twist * max(t, 0.0)), self.twist.copy()


@njit(cache=True)
def geodesic_reference(g_k, xi, s, ds, g, V):
    """The waypoint geodesic at s: g = g_k e^{s ξ̂} into ``g`` (4×4; e^{ξ̂} by
    :func:`motion.se3_kernels.exp_twist`) and its body velocity V = ṡ ξ into ``V``."""
    E = exp_twist(s * xi[0], s * xi[1], s * xi[2], s * xi[3], s * xi[4], s * xi[5])
    for r in range(4):
        for col in range(4):
            total = g_k[r, 3] if col == 3 else 0.0
            for j in range(3):
                total += g_k[r, j] * E[j][col]
            g[r, col] = total
    for i in range(6):
        V[i] = ds * xi[i]


class WaypointMotion(ObjectMotionGenerator):
    """Pose waypoints g_k (P) at times t_k: between them the geodesic g_k e^{s ξ̂_k},
    ξ_k = log(g_k⁻¹ g_{k+1}), with the quintic s; held at the last waypoint."""

    def __init__(self, times: Sequence[float], poses: Sequence[np.ndarray], **kwargs):
        t_k = np.asarray(times, dtype=float)
        if t_k.ndim != 1 or len(t_k) < 2 or np.any(np.diff(t_k) <= 0.0):
            raise ValueError("times must be at least two strictly increasing values")
        if len(poses) != len(t_k):
            raise ValueError("poses must have one pose per time")
        poses = [check_pose(g, f"poses[{k}]") for k, g in enumerate(poses)]
        super().__init__(start_pose=poses[0], **kwargs)
        self.times, self.poses = t_k, poses
        self._times = t_k.tolist()  # for bisect, in floats
        self.twists = [log_se3(inverse(a) @ b) for a, b in pairwise(poses)]

    def reference(self, t):
        times = self._times
        if t >= times[-1]:
            return self.poses[-1].copy(), np.zeros(6)
        k = max(bisect_right(times, t) - 1, 0)
        T = times[k + 1] - times[k]
        s, ds = quintic((t - times[k]) / T)
        ds = ds / T if t >= times[0] else 0.0
        # g_k e^{s ξ̂_k} and ṡ ξ_k in one compiled call (the reference: g_k @ se3.exp_se3(s ξ_k)).
        g, V = np.empty((4, 4)), np.empty(6)
        geodesic_reference(self.poses[k], self.twists[k], s, ds, g, V)
        return g, V
