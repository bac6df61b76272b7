"""cosam: grasp-force distribution and the CoSAM² control architecture.

The importable parts live in the top-level packages, one per concern:

* :mod:`grasp_forces` -- contact models, grasp map and the pluggable force solvers
  (the paper's Grasping Force Generator and its cross-validation methods);
* :mod:`motion` -- rigid-body and contact kinematics and the other CoSAM² modules;
* :mod:`sim` -- the MuJoCo/dm-control hand simulation that closes the loop;
* :mod:`benchmarks` -- solver and control-loop benchmarks.

This package only holds the ``cosam`` command-line front end.
"""

__version__ = "0.1.0"
