"""Per-tick cost of CoSAM2Pipeline.step (no physics), 2 and 3 fingers, force solver included.

    python -m benchmarks.pipeline_tick [--profile]

Prints the median step time, the median time left after subtracting grasp_forces.solve
(motion's own overhead) and the median per module (the pipeline's ``profile`` timings).
A synthetic hand, no simulator; ``cosam bench loop`` measures the simulator's scenarios.
"""

import sys
import time

import numpy as np

from motion.compliance import ComplianceMotionController, section5_gain
from motion.coordinated import CoordinatedMotionGenerator
from motion.forces import GraspForceGenerator
from motion.kinematics import DLSInverseKinematics, SerialChain, revolute_twist
from motion.object_motion import ScrewMotion
from motion.pipeline import MODULES, CoSAM2Pipeline
from motion.surfaces import Plane, Sphere
from motion.types import FingerSensing, SensedState

RHO = 0.05


def _rot_to(z):
    x = np.cross(z, [0.3, 0.1, 1.0])
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def setup(k, seed=5):
    rng = np.random.default_rng(seed)
    g_po = np.eye(4)
    g_po[:3, 3] = [0.01, 0.02, 0.15]
    dirs = {2: [[0.1, -1.0, 0.15], [-0.05, 1.0, 0.1]],
            3: [[0.1, -1.0, 0.15], [-0.8, 0.6, 0.1], [0.8, 0.6, -0.1]]}[k]
    chains, fingers = [], []
    for d in dirs:
        p = RHO * np.asarray(d) / np.linalg.norm(d)
        z = -p / RHO
        g = np.eye(4)
        g[:3, :3], g[:3, 3] = _rot_to(z), p
        g_pf = g_po @ g
        chains.append(SerialChain([revolute_twist(rng.normal(size=3), rng.normal(size=3) * 0.05)
                                   for _ in range(4)], g_pf))
        fingers.append(FingerSensing(np.zeros(4), g_pf, contact_point=p, contact_normal=z, wrench=np.zeros(6)))
    obj, tips = Sphere(RHO), [Plane() for _ in dirs]
    pipe = CoSAM2Pipeline(obj, tips, ScrewMotion([0.01, -0.02, 0.03, 0.2, -0.1, 0.3], mass=0.2),
                          CoordinatedMotionGenerator(obj, tips, lam=0.5),
                          GraspForceGenerator(obj, tips, mu=0.8, model="sf", torsional_mu=0.005),
                          ComplianceMotionController(section5_gain()), DLSInverseKinematics(chains))
    return pipe, SensedState(0.0, g_po, fingers)


def bench(k, n=400):
    """(median step, median step without the solver call, median per module), in ms."""
    pipe, sensed = setup(k)
    for _ in range(20):
        pipe.step(sensed, 0.001)
    pipe.profile = True
    commands = [pipe.step(sensed, 0.001) for _ in range(n)]
    steps = np.array([c.timings.step for c in commands]) * 1e3
    spent = np.array([c.forces.solve_time for c in commands]) * 1e3
    modules = {m: 1e3 * float(np.median([c.timings.modules[m] for c in commands])) for m in MODULES}
    return float(np.median(steps)), float(np.median(steps - spent)), modules


if __name__ == "__main__":
    if "--profile" in sys.argv:
        import cProfile
        import pstats
        pipe, sensed = setup(3)
        pr = cProfile.Profile()
        pr.enable()
        for _ in range(300):
            pipe.step(sensed, 0.001)
        pr.disable()
        pstats.Stats(pr).sort_stats("tottime").print_stats(25)
    for k in (2, 3):
        total, own, modules = bench(k)
        print(f"{k} fingers: step median {total:.3f} ms, without grasp_forces.solve {own:.3f} ms; "
              + ", ".join(f"{m} {t:.3f}" for m, t in modules.items()))
