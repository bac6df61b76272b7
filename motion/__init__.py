"""motion: rigid-body and contact kinematics and the CoSAM² modules (docs/motion.md).

The pipeline's data types are in :mod:`motion.types`, its module interfaces and the
:class:`~motion.pipeline.CoSAM2Pipeline` in :mod:`motion.pipeline`; the force generator
in :mod:`motion.forces`.  Contact models (wrench bases) and grasp maps are grasp_forces'
(:mod:`motion.contact_kinematics`, :mod:`motion.quality`).  No simulator is imported.
"""

from motion.compliance import ComplianceMotionController
from motion.coordinated import LAWS, CoordinatedMotionGenerator
from motion.kinematics import DLSInverseKinematics, SerialChain
from motion.object_motion import (
    ObjectMotionGenerator,
    ScrewMotion,
    StraightLineMotion,
    WaypointMotion,
)
from motion.pipeline import (
    BatchInverseKinematics,
    ComplianceController,
    CoSAM2Pipeline,
    ForceGenerator,
    InverseKinematics,
    MotionCoordinator,
    ObjectMotion,
    PrioritisedInverseKinematics,
    sensed_contacts,
)
from motion.surfaces import Cylinder, Ellipsoid, Plane, Sphere, Surface
from motion.types import (
    ContactCoordinates,
    ControlCommand,
    CoordinatedMotion,
    FingerCommand,
    FingerSensing,
    ForceResult,
    ObjectTarget,
    SensedState,
    StepTimings,
)

__all__ = [
    "LAWS",
    "BatchInverseKinematics",
    "CoSAM2Pipeline",
    "ComplianceController",
    "ComplianceMotionController",
    "ContactCoordinates",
    "ControlCommand",
    "CoordinatedMotion",
    "CoordinatedMotionGenerator",
    "Cylinder",
    "DLSInverseKinematics",
    "Ellipsoid",
    "FingerCommand",
    "FingerSensing",
    "ForceGenerator",
    "ForceResult",
    "InverseKinematics",
    "MotionCoordinator",
    "ObjectMotion",
    "ObjectMotionGenerator",
    "ObjectTarget",
    "Plane",
    "PrioritisedInverseKinematics",
    "ScrewMotion",
    "SensedState",
    "SerialChain",
    "Sphere",
    "StepTimings",
    "StraightLineMotion",
    "Surface",
    "WaypointMotion",
    "sensed_contacts",
]
