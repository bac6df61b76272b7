"""Finger kinematics of a loaded hand from MuJoCo: the pipeline's Inverse Kinematics.

:class:`MujocoFingerKinematics` implements :class:`motion.pipeline.InverseKinematics`
with the forward kinematics and Jacobians of the compiled model (``mj_kinematics``,
``mj_comPos``, ``mj_jacSite``) on a private ``MjData``, so ``motion`` keeps no simulator
import: the body Jacobian of the tip site F_i, rows (v, ω) in F_i
(docs/conventions.md), and the joint step of damped least squares within the model's
joint limits (:class:`motion.kinematics.DLSInverseKinematics`). The kinematics run
again only when a finger's joints change: a tick that asks for a finger's Jacobian and
pose at the same θ computes them once.
"""

from __future__ import annotations

import mujoco
import numpy as np

from motion.kinematics import DLSInverseKinematics
from sim.models import HandModel


def _span(indices: np.ndarray) -> slice | np.ndarray:
    """A slice for consecutive ``indices`` (a view, no copy), else the indices themselves."""
    start = int(indices[0])
    consecutive = np.array_equal(indices, np.arange(start, start + len(indices)))
    return slice(start, start + len(indices)) if consecutive else indices


class MujocoFingerKinematics(DLSInverseKinematics):
    """Jacobians and forward kinematics of ``hand``'s fingers from its MuJoCo model.

    ``damping`` and ``weights``: as :class:`~motion.kinematics.DLSInverseKinematics`.
    The joints of the other fingers stay at the hand's initial state."""

    def __init__(self, hand: HandModel, damping: float = 1e-3, weights=None):
        physics = hand.physics()
        self.model = physics.model.ptr
        self.data = mujoco.MjData(self.model)
        self.data.qpos[:] = physics.data.qpos
        name2id = mujoco.mj_name2id
        self._sites, self._qadr, self._dofs = [], [], []
        lower, upper = [], []
        for finger in hand.fingers:
            joints = np.array(
                [name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in finger.joints]
            )
            self._sites.append(name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, finger.tip_site))
            self._qadr.append(_span(self.model.jnt_qposadr[joints]))
            self._dofs.append(_span(self.model.jnt_dofadr[joints]))
            lower.append(self.model.jnt_range[joints, 0].copy())
            upper.append(self.model.jnt_range[joints, 1].copy())
        super().__init__(None, damping, lower, upper, weights)
        #: Per finger (lower, upper) joint range limits (rad), the model's.
        self.joint_limits = list(zip(lower, upper))
        self._sizes = [len(lo) for lo in lower]
        self._jac = np.zeros((6, self.model.nv))  # mj_jacSite's (jacp; jacr), written in place
        # Views of the MjData arrays (each attribute access of the bindings makes a new one).
        self._qpos = self.data.qpos
        self._site_xpos, self._site_xmat = self.data.site_xpos, self.data.site_xmat

    def _set(self, finger: int, theta) -> int:
        """Put θ into the finger's joints and bring the kinematics up to date (only when θ
        changed: every qpos was written before the last ``mj_kinematics``)."""
        theta = np.asarray(theta, dtype=float)
        if theta.shape != (self._sizes[finger],) or not np.isfinite(theta).all():
            raise ValueError(
                f"theta of finger {finger} must be {self._sizes[finger]} finite joint values"
            )
        qadr = self._qadr[finger]
        if not np.array_equal(self._qpos[qadr], theta):
            self._qpos[qadr] = theta
            mujoco.mj_kinematics(self.model, self.data)
            mujoco.mj_comPos(self.model, self.data)
        return self._sites[finger]

    def forward(self, finger: int, theta) -> np.ndarray:
        """g_pf(θ): the tip site's pose in the palm (world) frame."""
        site = self._set(finger, theta)
        g = np.eye(4)
        g[:3, :3] = self._site_xmat[site].reshape(3, 3)
        g[:3, 3] = self._site_xpos[site]
        return g

    def jacobian(self, finger: int, theta) -> np.ndarray:
        """Body Jacobian of F_i at θ (6 × n_i, rows (v, ω) in F_i), from ``mj_jacSite``:
        J^b = [Rᵀ jacp; Rᵀ jacr] (:func:`motion.kinematics.body_jacobian_from_world`)."""
        site = self._set(finger, theta)
        jac = self._jac
        mujoco.mj_jacSite(self.model, self.data, jac[:3], jac[3:], site)
        Rt = self._site_xmat[site].reshape(3, 3).T
        J = np.empty((6, self._sizes[finger]))
        columns = jac[:, self._dofs[finger]]
        np.matmul(Rt, columns[:3], out=J[:3])
        np.matmul(Rt, columns[3:], out=J[3:])
        return J
