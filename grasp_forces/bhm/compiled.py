"""``"bhm-newton"`` for the default weights as one compiled call: :func:`grasp_forces.kernels.tick`.

The kernel that :class:`grasp_forces.force_solver.ForceSolver` runs every tick, on the
grasp's own G: warm-started from ``problem.warm_start`` (the infeasible-start Newton
step of :func:`grasp_forces.bhm.newton.newton`), else from the squeeze start or the
squeeze along an internal force found by alternating projections or, where neither
exists, the least-Σ f_n point with a margin reached from the compiled barrier method's
phase I (docs/bhm.md, "Feasible start"), then the same Newton iterations as the Python loop
(:func:`grasp_forces.kernels.bhm_newton`). Anything but an optimum — no strict interior
(certified by the Python path's SOCP, which words the reason), a rank-deficient G, an
iteration limit — is left to the Python path.

:func:`fresh` is :func:`grasp_forces.solve`'s whole answer for the defaults on a grasp
seen for the first time: G formed in the kernel from the contacts, so nothing per grasp
is built in Python but the contacts' arrays and the :class:`~grasp_forces.problem.Solution`.
"""

from __future__ import annotations

import math
import time

import numpy as np

from grasp_forces import kernels as K
from grasp_forces.problem import BackendResult, ForceProblem, Solution, accept, acceptance_tol
from grasp_forces.scaling import LENGTH_BAND


def contact_arrays(contacts) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The kernel's per-contact arrays, writable (a read-only one is another compiled
    signature): model codes, μ, μ_t (1 where unused) and f_max (inf where unlimited)."""
    return (
        np.array([K.MODEL_CODES[c.model] for c in contacts], dtype=np.int64),
        np.array([c.mu for c in contacts], dtype=float),
        np.array([c.torsional_mu or 1.0 for c in contacts], dtype=float),
        np.array([math.inf if c.f_max is None else c.f_max for c in contacts], dtype=float),
    )


class KernelData:
    """Per-grasp arrays of the kernel: model codes, μ, μ_t, f_max and a writable copy of G."""

    def __init__(self, grasp):
        self.models, self.mu, self.mu_t, self.f_max = contact_arrays(grasp.contacts)
        self.G = np.array(grasp.G, dtype=float)  # writable: the kernel's G argument


class Scratch:
    """The kernel's working arrays for k contacts and m coordinates, shared by every grasp of
    that size (so solves do not run concurrently from several threads)."""

    def __init__(self, k: int, m: int):
        self.positions, self.normals = np.zeros((k, 3)), np.zeros((k, 3))
        self.frames = np.zeros((k, 3, 3))
        self.G, self.G_u, self.u = np.zeros((6, m)), np.zeros((6, K.U * k)), np.zeros(K.U * k)
        self.x = np.zeros(m)
        self.wrench = np.zeros(
            6
        )  # writable copies: a read-only array would be another compiled signature
        self.buffer = np.zeros(K.tick_buffer_size(k))


_SCRATCH: dict[tuple[int, int], Scratch] = {}


def _scratch(grasp) -> Scratch:
    size = (len(grasp.contacts), grasp.m)
    scratch = _SCRATCH.get(size)
    if scratch is None:
        scratch = _SCRATCH[size] = Scratch(*size)
    return scratch


def _tick(scratch: Scratch, arrays, G, wrench, warm: bool, tol: float, max_iter: int):
    """:func:`grasp_forces.kernels.tick` on a given G (x in and out through ``scratch.x``)."""
    models, mu, mu_t, f_max = arrays
    scratch.wrench[:] = wrench
    return K.tick(
        scratch.positions,
        scratch.normals,
        scratch.frames,
        True,
        models,
        mu,
        mu_t,
        f_max,
        scratch.wrench,
        scratch.x,
        warm,
        False,
        tol,
        max_iter,
        True,
        G,
        scratch.G_u,
        scratch.u,
        scratch.buffer,
    )


def _result(scratch: Scratch, nit: int, phi: float, cold: bool) -> BackendResult:
    result = BackendResult(scratch.x.copy(), "optimal", "compiled Newton", nit, fun=phi)
    result.info["start"] = "warm" if not cold else "compiled cold start"
    return result


def solve(problem: ForceProblem, tol: float, max_iter: int) -> BackendResult | None:
    """The compiled solve of ``problem`` (rank-6 grasp, default weights), or None when it did not
    reach an optimum (the caller then runs the Python path)."""
    grasp = problem.grasp
    kernel = grasp.derived("bhm-kernel", KernelData)
    scratch = _scratch(grasp)
    warm = problem.warm_start is not None
    if warm:
        scratch.x[:] = problem.warm_start
    arrays = (kernel.models, kernel.mu, kernel.mu_t, kernel.f_max)
    status, nit, phi, _, _, cold = _tick(
        scratch, arrays, kernel.G, problem.wrench, warm, tol, max_iter
    )
    return _result(scratch, nit, phi, cold) if status == K.OPTIMAL else None


#: Contact distances (m) from the origin within which a grasp is surely solved as given: a
#: factor √2 inside :data:`grasp_forces.scaling.LENGTH_BAND` (its rounded exponents).
_LENGTHS = tuple(math.ldexp(1.0, n) for n in (LENGTH_BAND[0], LENGTH_BAND[1]))


def fresh_tick(
    grasp, wrench: np.ndarray, tol: float, max_iter: int
) -> tuple[BackendResult, float, float] | None:
    """The cold compiled solve of a grasp whose G need not have been formed: G from the contacts'
    positions and frames in the kernel (:func:`grasp_forces.kernels.grasp_maps`, the formula of
    :func:`grasp_forces.contact.stacked_grasp_map`), its rank certified there. (result,
    ‖Gx − w‖, cone margin), the last two the quantities of :func:`grasp_forces.solve`'s
    acceptance test (in N: Φ keeps the forces unscaled), or None when the contacts lie outside
    the lengths surely solved as given or the kernel reached no optimum."""
    positions, frames = grasp.stacked
    size = math.sqrt(float(np.einsum("ij,ij->i", positions, positions).max()))
    if not _LENGTHS[0] <= size <= _LENGTHS[1]:
        return None
    scratch = _scratch(grasp)
    scratch.positions[:] = positions
    scratch.frames[:] = frames
    arrays = contact_arrays(grasp.contacts)
    models, mu, mu_t, _ = arrays
    K.grasp_maps(scratch.positions, scratch.frames, models, mu, mu_t, scratch.G, scratch.G_u)
    code, nit, phi, residual, margin, cold = _tick(
        scratch, arrays, scratch.G, wrench, False, tol, max_iter
    )
    if code != K.OPTIMAL:
        return None
    return _result(scratch, nit, phi, cold), residual, margin


def fresh(grasp, wrench: np.ndarray, tol: float, max_iter: int, start: float) -> Solution | None:
    """``"bhm-newton"`` with its defaults as :func:`grasp_forces.solve` answers it, from
    :func:`fresh_tick` and :func:`grasp_forces.problem.accept`; ``wrench`` validated, ``start``
    the ``time.perf_counter()`` the solve began at. None: the caller takes the general path."""
    found = fresh_tick(grasp, wrench, tol, max_iter)
    if found is None:
        return None
    result, residual, margin = found
    status, message = accept(result, acceptance_tol(wrench), residual, margin, 1.0)
    return Solution(
        x=result.x,
        status=status,
        success=status == "optimal",
        message=message,
        fun=math.nan if result.fun is None else float(result.fun),
        nit=result.nit,
        solve_time=time.perf_counter() - start,
        method="bhm-newton",
        objective_name="bhm",
        grasp=grasp,
        wrench=wrench,
        info=result.info,
    )
