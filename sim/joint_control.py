"""The Joint Level Controller of Figure 1: MuJoCo position actuators.

The fingers are position-controlled devices (paper, Section 2): each tick the
inverse-kinematics output — joint positions θ_i + θ̇_i dt — becomes the setpoint of
the joint's ``position`` actuator (a PD servo, kp and kv set in :mod:`sim.models`).
Contact force therefore arises only where a setpoint lies inside the object, which
is exactly what the compliance term K_c (F^d − F^m) of eq. (22) steers.

The servo runs at the physics rate: an increment planned at a control tick is ramped
linearly over the physics steps of the control period (:meth:`plan`, :meth:`substep`),
as a joint servo interpolates its trajectory.  Stepping the setpoint once per tick
instead makes the contact force saw-tooth at the control rate, and a sensor sampling
at the tick then sees a biased force (about 10 % low during the Section 5 lift).
"""

from __future__ import annotations

import mujoco
import numpy as np

from sim.models import HandModel


class JointLevelController:
    """Holds one position setpoint per finger joint and writes it to ``data.ctrl``.

    Setpoints are clipped to the actuators' control ranges.
    """

    def __init__(self, physics, hand: HandModel):
        self.model, self.data = physics.model.ptr, physics.data.ptr
        self._actuators = []
        for finger in hand.fingers:
            ids = np.array([mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in finger.actuators])
            if np.any(ids < 0):
                raise ValueError(f"actuators of {finger.name} not found in the model")
            self._actuators.append(ids)
        self._ranges = [self.model.actuator_ctrlrange[ids].T.copy() for ids in self._actuators]
        self._ramp = [np.zeros(len(ids)) for ids in self._actuators]
        self.hold_current()

    def hold_current(self) -> None:
        """Set every setpoint to the joint's current position (no motion, no force)."""
        for ids in self._actuators:
            joints = self.model.actuator_trnid[ids, 0]
            self.data.ctrl[ids] = self.data.qpos[self.model.jnt_qposadr[joints]]

    def setpoints(self, finger: int) -> np.ndarray:
        """The current setpoints θ_i^cmd of finger ``finger``."""
        return self.data.ctrl[self._actuators[finger]].copy()

    def command(self, finger: int, theta: np.ndarray) -> None:
        """Set finger ``finger``'s joint position setpoints."""
        ids = self._actuators[finger]
        theta = np.asarray(theta, dtype=float)
        if theta.shape != ids.shape or not np.all(np.isfinite(theta)):
            raise ValueError(f"theta for finger {finger} must be a finite array of shape {ids.shape}")
        low, high = self._ranges[finger]
        self.data.ctrl[ids] = np.clip(theta, low, high)

    def increment(self, finger: int, delta: np.ndarray) -> None:
        """Move finger ``finger``'s setpoints by ``delta`` (an incremental joint motion)."""
        self.command(finger, self.setpoints(finger) + np.asarray(delta, dtype=float))

    def plan(self, finger: int, delta: np.ndarray, substeps: int) -> None:
        """Spread the increment ``delta`` of finger ``finger`` over the next ``substeps``
        calls of :meth:`substep`."""
        delta = np.asarray(delta, dtype=float)
        if delta.shape != self._ramp[finger].shape or not np.all(np.isfinite(delta)):
            raise ValueError(f"delta for finger {finger} must be a finite array of shape {self._ramp[finger].shape}")
        if substeps < 1:
            raise ValueError(f"substeps must be >= 1, got {substeps}")
        self._ramp[finger] = delta / substeps

    def substep(self) -> None:
        """Advance every finger's setpoints by one physics step of their planned ramp
        (checked by :meth:`plan`, so written without :meth:`command`'s checks)."""
        ctrl = self.data.ctrl
        for step, ids, (low, high) in zip(self._ramp, self._actuators, self._ranges):
            if step.any():
                ctrl[ids] = np.clip(ctrl[ids] + step, low, high)
