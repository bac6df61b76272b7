"""The physics harness: MuJoCo at its own timestep, the CoSAM² pipeline at a control rate.

One control tick (every ``substeps`` MuJoCo steps, ``control_rate_hz`` = 1 /
(substeps · timestep)):

1. the sensors are read (:class:`sim.sensing.HandSensors`, with their noise and
   latency) and converted into a :class:`motion.types.SensedState`;
2. ``pipeline.step(sensed, dt)`` runs Figure 1's chain (Object Motion Generator →
   Coordinated Motion Generator → Grasping Force Generator → Compliance Motion
   Controller, eq. 22 → Inverse Kinematics);
3. the Joint Level Controller adds the incremental joint motion θ̇_i dt to the position
   setpoints, ramped over the control period (the paper's "incremental joint motions";
   commanding the measured θ_i plus θ̇_i dt instead would throw away, each tick, the
   setpoint offset inside the object that produces the grasping force).

Before t = 0 the object is held by a weld while the fingers establish the desired
grasping forces through the compliance term alone (grasp acquisition, ``acquire_s``);
the weld is then released and the task starts.  Every tick is logged with the true
(simulator) state next to what the controller saw.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import mujoco
import numpy as np

from motion.pipeline import CoSAM2Pipeline
from motion.types import ControlCommand
from sim.joint_control import JointLevelController
from sim.models import HandModel
from sim.sensing import HandReading, HandSensors, LostContact, SensorNoise


@dataclass(frozen=True)
class LoopConfig:
    """control_rate_hz: pipeline rate (must divide the physics rate 1/timestep);
    acquire_s: grasp-acquisition time on the weld before t = 0; noise, latency: sensor
    imperfections (latency in control ticks)."""

    control_rate_hz: float = 500.0
    acquire_s: float = 0.3
    noise: SensorNoise = field(default_factory=SensorNoise)
    latency: int = 0

    def __post_init__(self) -> None:
        if not self.control_rate_hz > 0:
            raise ValueError(f"control_rate_hz must be positive, got {self.control_rate_hz}")
        if not self.acquire_s >= 0:
            raise ValueError(f"acquire_s must be >= 0, got {self.acquire_s}")
        if self.latency < 0:
            raise ValueError(f"latency must be >= 0, got {self.latency}")


@dataclass
class TickRecord:
    """One control tick: the command and the true state right after sensing."""

    time: float
    command: ControlCommand
    truth: HandReading
    slip_speed: np.ndarray  # per finger: tangential sliding speed at the contact (m/s)
    spin_speed: np.ndarray  # per finger: relative spin about the normal (rad/s)


@dataclass
class RunLog:
    """What a run produced: the ticks from t = 0 on, and how it ended: ``dropped``
    (the object was lost) or ``aborted`` (the Grasping Force Generator failed, so the
    loop had no force to command; ``abort_reason`` holds its status)."""

    ticks: list[TickRecord]
    control_dt: float
    timestep: float
    dropped: bool
    drop_time: float | None
    drop_reason: str
    aborted: bool = False
    abort_reason: str = ""


class ForceFailure(RuntimeError):
    """The Grasping Force Generator returned no solution."""


def check_forces(result, time: float) -> None:
    """Raise :class:`ForceFailure` unless the force solver succeeded."""
    if not result.success:
        raise ForceFailure(f"Grasping Force Generator failed at t = {time:.3f} s: {result.status}: {result.message}")


class ClosedLoop:
    """Runs ``pipeline`` against ``hand`` in MuJoCo.

    ``acquire`` is called once per acquisition tick with (sensed state, dt) and must
    return the joint increments for every finger (the experiment builds it from the
    pipeline's own force generator, compliance controller and IK).
    """

    def __init__(self, hand: HandModel, pipeline: CoSAM2Pipeline, config: LoopConfig,
                 acquire: Callable | None = None):
        self.hand, self.pipeline, self.config = hand, pipeline, config
        self.physics = hand.physics()
        self.model, self.data = self.physics.model.ptr, self.physics.data.ptr
        timestep = float(self.model.opt.timestep)
        substeps = round(1.0 / (config.control_rate_hz * timestep))
        if substeps < 1 or abs(substeps * timestep * config.control_rate_hz - 1.0) > 1e-9:
            raise ValueError(f"control_rate_hz={config.control_rate_hz} must divide the physics rate "
                             f"{1.0 / timestep:g} Hz")
        self.substeps = substeps
        self.control_dt = substeps * timestep
        self.sensors = HandSensors(self.physics, hand, config.noise, config.latency)
        self.joints = JointLevelController(self.physics, hand)
        self.acquire = acquire
        self._weld = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_EQUALITY, hand.hold_weld)
        self._pads = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, f.pad_geom) for f in hand.fingers]
        self._pad_bodies = [int(self.model.geom_bodyid[g]) for g in self._pads]
        self._jac = (np.zeros((3, self.model.nv)), np.zeros((3, self.model.nv)))
        self.sensed_qpos = self.data.qpos.copy()
        self.sensed_qvel = self.data.qvel.copy()

    def _advance(self) -> None:
        """Run the physics steps of one control period.  The sensors then read the state
        at the start of the last step together with the forces MuJoCo applied during
        it (``mj_step`` leaves kinematics, contacts and constraint forces of the
        pre-integration state in ``data``; the joint positions and velocities of that
        state are kept in ``sensed_qpos``/``sensed_qvel``).  An ``mj_forward`` at the
        new state would instead evaluate the forces with the setpoint one ramp step
        behind, not the force the fingers apply."""
        for _ in range(self.substeps):
            self.joints.substep()
            self.sensed_qpos[:] = self.data.qpos
            self.sensed_qvel[:] = self.data.qvel
            mujoco.mj_step(self.model, self.data)
        self.sensors.set_state(self.sensed_qpos, float(self.data.time) - float(self.model.opt.timestep))

    def _point_velocity(self, body: int, point: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        jacp, jacr = self._jac
        mujoco.mj_jac(self.model, self.data, jacp, jacr, point, body)
        return jacp @ self.sensed_qvel, jacr @ self.sensed_qvel

    def _sliding(self, truth: HandReading) -> tuple[np.ndarray, np.ndarray]:
        """Tangential sliding speed and relative spin of every pad on the object at its
        contact (rolling contributes neither)."""
        slip, spin = np.zeros(len(truth.fingers)), np.zeros(len(truth.fingers))
        obj = self.sensors.object_body
        for i, (finger, body) in enumerate(zip(truth.fingers, self._pad_bodies)):
            c = finger.contact
            if not c.active:
                continue
            v_o, w_o = self._point_velocity(obj, c.point)
            v_f, w_f = self._point_velocity(body, c.point)
            dv = v_f - v_o
            slip[i] = np.linalg.norm(dv - (dv @ c.normal) * c.normal)
            spin[i] = abs((w_f - w_o) @ c.normal)
        return slip, spin

    def _drop_reason(self, truth: HandReading, start_height: float) -> str:
        if not all(f.contact.active for f in truth.fingers):
            return "a finger lost contact with the object"
        if truth.g_po[2, 3] < start_height - 0.03:
            return "the object fell more than 30 mm"
        return ""

    def _tick_pipeline(self) -> tuple[ControlCommand, HandReading]:
        sensed = self.sensors.to_sensed_state(self.sensors.sensed_reading())
        command = self.pipeline.step(sensed, self.control_dt)
        check_forces(command.forces, sensed.time)
        for i, finger in enumerate(command.fingers):
            self.joints.plan(i, finger.theta_dot * self.control_dt, self.substeps)
        return command, self.sensors.read()

    def run(self, duration: float, on_tick: Callable[["ClosedLoop"], None] | None = None) -> RunLog:
        """Acquire the grasp on the weld, release it, and run the task for ``duration`` s;
        ``on_tick(self)`` is called after every control tick (progress bar, video)."""
        if not duration > 0:
            raise ValueError(f"duration must be positive, got {duration}")
        data = self.data
        data.eq_active[self._weld] = 1
        data.time = -self.config.acquire_s
        mujoco.mj_forward(self.model, data)
        self.sensed_qpos[:], self.sensed_qvel[:] = data.qpos, data.qvel
        self.sensors.set_state(self.sensed_qpos, float(data.time))
        n_acquire = int(round(self.config.acquire_s / self.control_dt))
        try:
            for _ in range(n_acquire):
                if self.acquire is not None:
                    sensed = self.sensors.to_sensed_state(self.sensors.sensed_reading())
                    for i, delta in enumerate(self.acquire(sensed, self.control_dt)):
                        self.joints.plan(i, delta, self.substeps)
                self._advance()
        except ForceFailure as exc:
            return RunLog([], self.control_dt, float(self.model.opt.timestep), False, None, "",
                          aborted=True, abort_reason=str(exc))
        data.eq_active[self._weld] = 0
        for i in range(len(self.hand.fingers)):
            self.joints.plan(i, np.zeros(len(self.hand.fingers[i].joints)), 1)
        data.time = 0.0
        mujoco.mj_forward(self.model, data)
        self.sensed_qpos[:], self.sensed_qvel[:] = data.qpos, data.qvel
        self.sensors.set_state(self.sensed_qpos, 0.0)
        start_height = float(data.xpos[self.sensors.object_body][2])
        ticks: list[TickRecord] = []
        n_ticks = int(round(duration / self.control_dt))
        dropped, drop_time, reason, abort = False, None, "", ""
        for _ in range(n_ticks):
            try:
                command, truth = self._tick_pipeline()
            except LostContact as exc:
                dropped, drop_time, reason = True, float(data.time), str(exc)
                break
            except ForceFailure as exc:
                abort = str(exc)
                break
            slip, spin = self._sliding(truth)
            ticks.append(TickRecord(float(truth.time), command, truth, slip, spin))
            reason = self._drop_reason(truth, start_height)
            if reason:
                dropped, drop_time = True, float(data.time)
                break
            self._advance()
            if on_tick is not None:
                on_tick(self)
        return RunLog(ticks=ticks, control_dt=self.control_dt, timestep=float(self.model.opt.timestep),
                      dropped=dropped, drop_time=drop_time, drop_reason=reason, aborted=bool(abort),
                      abort_reason=abort)
