"""motion: rigid-body and contact kinematics and the CoSAM² modules (docs/motion.md).

The pipeline's data types are in :mod:`motion.types`, its module interfaces and the
:class:`~motion.pipeline.CoSAM2Pipeline` in :mod:`motion.pipeline`; the force generator
in :mod:`motion.forces`.  Contact models (wrench bases) and grasp maps are grasp_forces'
(:mod:`motion.contact_kinematics`, :mod:`motion.quality`).  No simulator is imported.
"""

from motion.compliance import ComplianceMotionController
from motion.coordinated import CoordinatedMotionGenerator
from motion.kinematics import DLSInverseKinematics, SerialChain
from motion.object_motion import ObjectMotionGenerator, ScrewMotion, StraightLineMotion, WaypointMotion
from motion.pipeline import (CoSAM2Pipeline, ComplianceController, ForceGenerator, InverseKinematics,
                             MotionCoordinator, ObjectMotion, sensed_contacts)
from motion.surfaces import Cylinder, Ellipsoid, Plane, Sphere, Surface
from motion.types import (ContactCoordinates, ControlCommand, CoordinatedMotion, FingerCommand,
                          FingerSensing, ForceResult, ObjectTarget, SensedState, StepTimings)

__all__ = [
    "ComplianceMotionController", "CoordinatedMotionGenerator", "DLSInverseKinematics",
    "ObjectMotionGenerator", "ScrewMotion", "SerialChain", "StraightLineMotion", "WaypointMotion",
    "CoSAM2Pipeline", "ComplianceController", "ContactCoordinates", "ControlCommand",
    "CoordinatedMotion", "Cylinder", "Ellipsoid", "FingerCommand", "FingerSensing",
    "ForceGenerator", "ForceResult", "InverseKinematics", "MotionCoordinator", "ObjectMotion",
    "ObjectTarget", "Plane", "SensedState", "Sphere", "StepTimings", "Surface", "sensed_contacts",
]
