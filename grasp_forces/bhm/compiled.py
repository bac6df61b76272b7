"""``"bhm-newton"`` for the default weights as one compiled call: :func:`grasp_forces.kernels.tick`.

The kernel that :class:`grasp_forces.force_solver.ForceSolver` runs every tick, on the
grasp's own G: warm-started from ``problem.warm_start`` (the infeasible-start Newton
step of :func:`grasp_forces.bhm.newton.newton`), else from the squeeze start or, where
it does not exist, the least-Σ f_n point with a margin reached from an internal force
found by alternating projections or from the compiled barrier method's phase I
(docs/bhm.md, "Feasible start"), then the same Newton iterations as the Python loop
(:func:`grasp_forces.kernels.bhm_newton`). Anything but an optimum — no strict interior
(certified by the Python path's SOCP, which words the reason), a rank-deficient G, an
iteration limit — is left to the Python path.
"""

from __future__ import annotations

import math

import numpy as np

from grasp_forces import kernels as K
from grasp_forces.problem import BackendResult, ForceProblem


class KernelData:
    """Per-grasp arrays of the kernel: model codes, μ, μ_t, f_max and a writable copy of G."""

    def __init__(self, grasp):
        contacts = grasp.contacts
        self.models = np.array([K.MODEL_CODES[c.model] for c in contacts], dtype=np.int64)
        self.mu = np.array([c.mu for c in contacts], dtype=float)
        self.mu_t = np.array([c.torsional_mu or 1.0 for c in contacts], dtype=float)
        self.f_max = np.array(
            [math.inf if c.f_max is None else c.f_max for c in contacts], dtype=float
        )
        self.G = np.array(grasp.G, dtype=float)  # writable: the kernel's G argument


class Scratch:
    """The kernel's working arrays for k contacts and m coordinates, shared by every grasp of
    that size (so solves do not run concurrently from several threads)."""

    def __init__(self, k: int, m: int):
        self.unused = (
            np.zeros((k, 3)),
            np.zeros((k, 3)),
            np.zeros((k, 3, 3)),
        )  # no frames: G is given
        self.G_u, self.u = np.zeros((6, K.U * k)), np.zeros(K.U * k)
        self.x = np.zeros(m)
        self.wrench = np.zeros(
            6
        )  # writable copies: a read-only array would be another compiled signature
        self.buffer = np.zeros(K.tick_buffer_size(k))


_SCRATCH: dict[tuple[int, int], Scratch] = {}


def solve(problem: ForceProblem, tol: float, max_iter: int) -> BackendResult | None:
    """The compiled solve of ``problem`` (rank-6 grasp, default weights), or None when it did not
    reach an optimum (the caller then runs the Python path)."""
    grasp = problem.grasp
    kernel = grasp.derived("bhm-kernel", KernelData)
    size = (len(grasp.contacts), grasp.m)
    scratch = _SCRATCH.get(size)
    if scratch is None:
        scratch = _SCRATCH[size] = Scratch(*size)
    warm = problem.warm_start is not None
    if warm:
        scratch.x[:] = problem.warm_start
    positions, normals, frames = scratch.unused
    wrench = scratch.wrench
    wrench[:] = problem.wrench
    status, nit, phi, _, _, cold = K.tick(
        positions,
        normals,
        frames,
        True,
        kernel.models,
        kernel.mu,
        kernel.mu_t,
        kernel.f_max,
        wrench,
        scratch.x,
        warm,
        False,
        tol,
        max_iter,
        True,
        kernel.G,
        scratch.G_u,
        scratch.u,
        scratch.buffer,
    )
    if status != K.OPTIMAL:
        return None
    result = BackendResult(scratch.x.copy(), "optimal", "compiled Newton", nit, fun=phi)
    result.info["start"] = "warm" if not cold else "compiled cold start"
    return result
