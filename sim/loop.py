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
(simulator) state next to what the controller saw.  The sliding of every pad on the object
(tangential speed and spin at the contact) is sampled after every physics step, not
once per tick, so sliding between two control ticks is not missed.  Pushes
(:class:`sim.disturbances.Push`) are applied to the object at every physics step they
cover.

A run ends as an outcome in its :class:`RunLog`, never an exception: a finger losing
contact or the object falling (dropped), or ``max_failed_ticks`` consecutive ticks
without a solver's force answer (aborted; the Grasping Force Generator's fallback chain,
:mod:`motion.forces`, makes a single failed solve a non-event).  Acquisition ticks are
logged too, so a run that ends during acquisition still has its ticks.
"""

from __future__ import annotations

import contextlib
import gc
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import mujoco
import numpy as np

from motion.forces import HELD
from motion.pipeline import CoSAM2Pipeline
from motion.rigid import cross
from motion.types import ControlCommand, SensedState
from sim.disturbances import Push, push_wrench
from sim.joint_control import JointLevelController
from sim.models import HandModel
from sim.sensing import HandReading, HandSensors, LostContact, SensorNoise


@dataclass(frozen=True)
class LoopConfig:
    """control_rate_hz: pipeline rate (must divide the physics rate 1/timestep);
    acquire_s: grasp-acquisition time on the weld before t = 0; noise, latency: sensor
    imperfections (latency in control ticks); pushes: external wrenches on the object
    (task time, applied at every physics step they cover); max_failed_ticks: the run
    aborts after this many consecutive ticks without a solver's force answer."""

    control_rate_hz: float = 500.0
    acquire_s: float = 0.3
    noise: SensorNoise = field(default_factory=SensorNoise)
    latency: int = 0
    pushes: tuple[Push, ...] = ()
    max_failed_ticks: int = 50

    def __post_init__(self) -> None:
        if not self.control_rate_hz > 0:
            raise ValueError(f"control_rate_hz must be positive, got {self.control_rate_hz}")
        if not self.acquire_s >= 0:
            raise ValueError(f"acquire_s must be >= 0, got {self.acquire_s}")
        if self.latency < 0:
            raise ValueError(f"latency must be >= 0, got {self.latency}")
        if self.max_failed_ticks < 1:
            raise ValueError(f"max_failed_ticks must be >= 1, got {self.max_failed_ticks}")


@dataclass
class TickRecord:
    """One control tick: the command and the true state right after sensing."""

    time: float
    command: ControlCommand
    truth: HandReading
    #: per finger: mean tangential sliding speed at the contact over the control period
    #: that starts at this tick (m/s) — the distance slid, summed over every physics step
    #: of the period, divided by the period; zero when the run ended at this tick.
    slip_speed: np.ndarray
    #: per finger: mean relative spin rate about the normal over the same period (rad/s).
    spin_speed: np.ndarray


@dataclass
class RunLog:
    """What a run produced and how it ended.

    ticks: the task's ticks, from t = 0 on; acquisition: the grasp-acquisition ticks
    before it (negative times).  dropped: the object was lost — drop_reason
    ``"lost_contact"`` (a finger lost contact; ``lost_contact_finger`` is its 1-based
    number) or ``"fell"`` (the object fell more than 30 mm), at ``drop_time``;
    drop_detail says it in words.  aborted: the Grasping Force Generator gave no
    solver's answer for ``LoopConfig.max_failed_ticks`` consecutive ticks;
    abort_reason holds the last tick's failures.  ended_in: "acquisition" or "task".
    """

    ticks: list[TickRecord]
    control_dt: float
    timestep: float
    acquisition: list[TickRecord] = field(default_factory=list)
    dropped: bool = False
    drop_time: float | None = None
    drop_reason: str = ""
    drop_detail: str = ""
    lost_contact_finger: int | None = None
    aborted: bool = False
    abort_reason: str = ""
    ended_in: str = "task"


def _nothing() -> None:
    """``keep`` where the heap is not frozen here."""


@contextlib.contextmanager
def frozen_heap() -> Iterator[Callable[[], None]]:
    """Run a control loop with the heap built so far frozen (``gc.freeze``): the collector
    never walks the models, solvers and imported modules inside a tick (a full collection
    of that heap takes ≈ 0.1 s, a hundred ticks at 1 kHz).  Yields ``keep``, which freezes
    what was made since (a tick's log record, kept to the end anyway), so no collection
    walks more than one tick's objects.  Garbage made before is collected first; the heap
    is unfrozen after.  Where the caller has frozen the heap, it is left as it is and
    ``keep`` does nothing."""
    if gc.get_freeze_count():
        yield _nothing
        return
    gc.collect()
    gc.freeze()
    try:
        yield gc.freeze
    finally:
        gc.unfreeze()


def solved(command: ControlCommand) -> bool:
    """Whether a solver answered this tick's force problem: the Grasping Force Generator
    succeeded, and not by carrying the last forces over (``motion.forces.HELD``)."""
    return bool(command.forces.success) and command.forces.status != HELD


class ClosedLoop:
    """Runs ``pipeline`` against ``hand`` in MuJoCo.

    ``acquire`` is called once per acquisition tick with (sensed state, dt) and returns
    that tick's :class:`~motion.types.ControlCommand` (the scenario builds it from the
    pipeline's own force generator, compliance controller and IK).
    """

    def __init__(
        self,
        hand: HandModel,
        pipeline: CoSAM2Pipeline,
        config: LoopConfig,
        acquire: Callable[[SensedState, float], ControlCommand],
    ):
        self.hand, self.pipeline, self.config = hand, pipeline, config
        self.physics = hand.physics()
        self.model, self.data = self.physics.model.ptr, self.physics.data.ptr
        timestep = float(self.model.opt.timestep)
        substeps = round(1.0 / (config.control_rate_hz * timestep))
        if substeps < 1 or abs(substeps * timestep * config.control_rate_hz - 1.0) > 1e-9:
            raise ValueError(
                f"control_rate_hz={config.control_rate_hz} must divide the physics rate "
                f"{1.0 / timestep:g} Hz"
            )
        self.substeps = substeps
        self.control_dt = substeps * timestep
        self.sensors = HandSensors(self.physics, hand, config.noise, config.latency)
        self.joints = JointLevelController(self.physics, hand)
        self.acquire = acquire
        self._weld = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_EQUALITY, hand.hold_weld)
        self._pads = [
            mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, f.pad_geom)
            for f in hand.fingers
        ]
        self._pad_bodies = [int(self.model.geom_bodyid[g]) for g in self._pads]
        self._vel = np.zeros((2, 6))
        self.sensed_qpos = self.data.qpos.copy()
        # Read by no controller: kept as the independent reference (the Jacobian velocity)
        # that tests/sim/test_sim_metrics.py checks the sliding speed against.
        self.sensed_qvel = self.data.qvel.copy()
        self._failed_streak = 0
        #: Freezes each tick's new objects (:func:`frozen_heap`'s ``keep``, during :meth:`run`).
        self._keep: Callable[[], None] = _nothing

    def _advance(self, truth: HandReading | None = None, record: TickRecord | None = None) -> None:
        """Run the physics steps of one control period.  The sensors then read the state
        at the start of the last step together with the forces MuJoCo applied during
        it (``mj_step`` leaves kinematics, contacts and constraint forces of the
        pre-integration state in ``data``; the joint positions and velocities of that
        state are kept in ``sensed_qpos``/``sensed_qvel``).  An ``mj_forward`` at the
        new state would instead evaluate the forces with the setpoint one ramp step
        behind, not the force the fingers apply.

        With ``truth`` (the reading at the start of the period) the sliding of every pad
        on the object is sampled after every physics step and its period means are
        stored in ``record.slip_speed``/``record.spin_speed``."""
        anchors = self._anchors(truth) if truth is not None else None
        slip = np.zeros(len(self._pad_bodies))
        spin = np.zeros(len(self._pad_bodies))
        last = self.substeps - 1
        pushes, obj = self.config.pushes, self.sensors.object_body
        for k in range(self.substeps):
            self.joints.substep()
            if pushes:
                self.data.xfrc_applied[obj] = push_wrench(pushes, float(self.data.time))
            if k == last:
                self.sensed_qpos[:] = self.data.qpos
                self.sensed_qvel[:] = self.data.qvel
            mujoco.mj_step(self.model, self.data)
            if anchors is not None:
                self._sliding(anchors, slip, spin)
        self.sensors.set_state(
            self.sensed_qpos, float(self.data.time) - float(self.model.opt.timestep)
        )
        if record is not None:
            record.slip_speed[:] = slip / self.substeps
            record.spin_speed[:] = spin / self.substeps

    def _anchors(self, truth: HandReading) -> list[tuple[np.ndarray, np.ndarray] | None]:
        """Per finger the sensed contact point and normal in the object's body frame (None
        without contact), so that each physics step evaluates the sliding where the
        contact is then (it moves with the object; its rolling over one control period
        is below a micrometre)."""
        obj = self.sensors.object_body
        x, R = self.data.xpos[obj], self.data.xmat[obj].reshape(3, 3)
        return [
            (R.T @ (f.contact.point - x), R.T @ f.contact.normal) if f.contact.active else None
            for f in truth.fingers
        ]

    def _sliding(self, anchors, slip: np.ndarray, spin: np.ndarray) -> None:
        """Add the tangential sliding speed and the relative spin rate of every pad on the
        object at its contact (rolling contributes neither) in the state ``mj_step``
        left in ``data``: the pre-step kinematics with the pre-step body velocities
        (``cvel``), i.e. the state of ``sensed_qpos``/``sensed_qvel``."""
        model, data, vel = self.model, self.data, self._vel
        obj = self.sensors.object_body
        x_o, R_o = data.xpos[obj], data.xmat[obj].reshape(3, 3)
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_XBODY, obj, vel[0], 0)
        w_o, v_o = vel[0, :3], vel[0, 3:]
        for i, (anchor, body) in enumerate(zip(anchors, self._pad_bodies)):
            if anchor is None:
                continue
            point, normal = x_o + R_o @ anchor[0], R_o @ anchor[1]
            mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_XBODY, body, vel[1], 0)
            w_f, v_f = vel[1, :3], vel[1, 3:]
            dv = v_f + cross(w_f, point - data.xpos[body]) - v_o - cross(w_o, point - x_o)
            slip[i] += math.sqrt(max(dv @ dv - (dv @ normal) ** 2, 0.0))
            spin[i] += abs((w_f - w_o) @ normal)

    def _drop(self, truth: HandReading, start_height: float) -> tuple[str, int | None]:
        """(drop reason, 1-based finger that lost contact) of the true state; ("", None): held."""
        for i, finger in enumerate(truth.fingers):
            if not finger.contact.active:
                return "lost_contact", i + 1
        if truth.g_po[2, 3] < start_height - 0.03:
            return "fell", None
        return "", None

    def _tick(
        self, controller: Callable, log: RunLog, ticks: list[TickRecord], start_height: float
    ) -> bool:
        """One control tick of ``controller(sensed, dt) -> ControlCommand``: sense, command,
        record, check, advance the physics.  Returns False when the run ends here (``log``
        then says why)."""
        reading = self.sensors.sensed_reading()
        truth = self.sensors.latest
        try:
            sensed = self.sensors.to_sensed_state(reading)
        except LostContact as exc:
            self._end_dropped(log, "lost_contact", exc.finger)
            return False
        command = controller(sensed, self.control_dt)
        for i, finger in enumerate(command.fingers):
            self.joints.plan(i, finger.theta_dot * self.control_dt, self.substeps)
        n = len(truth.fingers)
        record = TickRecord(float(truth.time), command, truth, np.zeros(n), np.zeros(n))
        ticks.append(record)
        self._keep()
        self._failed_streak = 0 if solved(command) else self._failed_streak + 1
        if self._failed_streak >= self.config.max_failed_ticks:
            log.aborted = True
            log.abort_reason = (
                f"no force solution for {self._failed_streak} consecutive ticks at "
                f"t = {truth.time:.3f} s: {command.forces.status}: {command.forces.message}"
            )
            return False
        reason, finger = self._drop(truth, start_height)
        if reason:
            self._end_dropped(log, reason, finger)
            return False
        self._advance(truth, record)
        return True

    def _end_dropped(self, log: RunLog, reason: str, finger: int | None) -> None:
        log.dropped, log.drop_time, log.drop_reason, log.lost_contact_finger = (
            True,
            float(self.data.time),
            reason,
            finger,
        )
        log.drop_detail = (
            f"finger {finger} lost contact with the object"
            if reason == "lost_contact"
            else "the object fell more than 30 mm"
        )

    def run(self, duration: float, on_tick: Callable[[ClosedLoop], None] | None = None) -> RunLog:
        """Acquire the grasp on the weld, release it, and run the task for ``duration`` s;
        ``on_tick(self)`` is called after every task tick (progress bar, video).  The run
        ends early — as an outcome in the returned log, never an exception — when the
        object is dropped or the force generator fails for too long (:class:`RunLog`)."""
        if not duration > 0:
            raise ValueError(f"duration must be positive, got {duration}")
        with frozen_heap() as self._keep:
            try:
                return self._run(duration, on_tick)
            finally:
                self._keep = _nothing

    def _run(self, duration: float, on_tick: Callable[[ClosedLoop], None] | None) -> RunLog:
        """:meth:`run`'s acquisition and task, on the frozen heap."""
        data = self.data
        log = RunLog(ticks=[], control_dt=self.control_dt, timestep=float(self.model.opt.timestep))
        self._failed_streak = 0
        data.eq_active[self._weld] = 1
        data.time = -self.config.acquire_s
        mujoco.mj_forward(self.model, data)
        self.sensed_qpos[:], self.sensed_qvel[:] = data.qpos, data.qvel
        self.sensors.set_state(self.sensed_qpos, float(data.time))
        start_height = float(data.xpos[self.sensors.object_body][2])
        log.ended_in = "acquisition"
        for _ in range(round(self.config.acquire_s / self.control_dt)):
            if not self._tick(self.acquire, log, log.acquisition, start_height):
                return log
        log.ended_in = "task"
        data.eq_active[self._weld] = 0
        for i in range(len(self.hand.fingers)):
            self.joints.plan(i, np.zeros(len(self.hand.fingers[i].joints)), 1)
        data.time = 0.0
        mujoco.mj_forward(self.model, data)
        self.sensed_qpos[:], self.sensed_qvel[:] = data.qpos, data.qvel
        self.sensors.set_state(self.sensed_qpos, 0.0)
        start_height = float(data.xpos[self.sensors.object_body][2])
        for _ in range(round(duration / self.control_dt)):
            if not self._tick(self.pipeline.step, log, log.ticks, start_height):
                break
            if on_tick is not None:
                on_tick(self)
        return log
