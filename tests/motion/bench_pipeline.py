"""Per-tick cost of CoSAM2Pipeline.step (no physics), 2 and 3 fingers, force solver included.

    /tmp/venv/bin/python tests/motion/bench_pipeline.py [--profile]

Prints the median step time and the median time left after subtracting grasp_forces.solve
(motion's own overhead).  Not collected by pytest (no timing asserts anywhere).
"""

import sys
import time

import numpy as np

import motion.forces
from motion.compliance import ComplianceMotionController, section5_gain
from motion.coordinated import CoordinatedMotionGenerator
from motion.forces import GraspForceGenerator
from motion.kinematics import DLSInverseKinematics, SerialChain, revolute_twist
from motion.object_motion import ScrewMotion
from motion.pipeline import CoSAM2Pipeline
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
    pipe, sensed = setup(k)
    solve = motion.forces.solve
    spent = []

    def timed(*a, **kw):
        t = time.perf_counter()
        out = solve(*a, **kw)
        spent.append(time.perf_counter() - t)
        return out

    motion.forces.solve = timed
    try:
        for _ in range(20):
            pipe.step(sensed, 0.001)
        steps = []
        spent.clear()
        for _ in range(n):
            t = time.perf_counter()
            pipe.step(sensed, 0.001)
            steps.append(time.perf_counter() - t)
    finally:
        motion.forces.solve = solve
    steps, spent = np.array(steps) * 1e3, np.array(spent) * 1e3
    return float(np.median(steps)), float(np.median(steps - spent))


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
        total, own = bench(k)
        print(f"{k} fingers: step median {total:.3f} ms, without grasp_forces.solve {own:.3f} ms")
