"""motion: rigid-body and contact kinematics and the CoSAM² modules (docs/motion.md).

The pipeline's data types are in :mod:`motion.types`, its module interfaces and the
:class:`~motion.pipeline.CoSAM2Pipeline` in :mod:`motion.pipeline`.  No simulator is
imported here.
"""

from motion.pipeline import (CoSAM2Pipeline, ComplianceController, ForceGenerator, InverseKinematics,
                             MotionCoordinator, ObjectMotion, sensed_contacts)
from motion.surfaces import Cylinder, Ellipsoid, Plane, Sphere, Surface
from motion.types import (ContactCoordinates, ControlCommand, CoordinatedMotion, FingerCommand,
                          FingerSensing, ForceResult, ObjectTarget, SensedState)

__all__ = [
    "CoSAM2Pipeline", "ComplianceController", "ContactCoordinates", "ControlCommand",
    "CoordinatedMotion", "Cylinder", "Ellipsoid", "FingerCommand", "FingerSensing",
    "ForceGenerator", "ForceResult", "InverseKinematics", "MotionCoordinator", "ObjectMotion",
    "ObjectTarget", "Plane", "SensedState", "Sphere", "Surface", "sensed_contacts",
]
