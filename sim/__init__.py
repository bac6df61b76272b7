"""sim: a MuJoCo/dm-control hand simulation closing the full CoSAM² loop (docs/simulation.md).

Modules: :mod:`sim.models` (MJCF hands), :mod:`sim.sensing` (tactile, force and
vision sensing), :mod:`sim.joint_control` (the Joint Level Controller),
:mod:`sim.calibration` (the slip measurement behind the contact settings),
:mod:`sim.loop` (the physics/control harness), :mod:`sim.experiment` (the Section 5 and
three-finger scenarios and their metrics), :mod:`sim.plots`, :mod:`sim.video` and
:mod:`sim.cli` (``cosam demo``).
"""
