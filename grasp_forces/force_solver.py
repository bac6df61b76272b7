"""A per-tick BHM force solver for control loops, in the manner of OSQP's setup/update/solve.

:class:`ForceSolver` is set up once for a grasp's structure (k contacts, their models,
μ, μ_t, f_max, tolerance); each tick :meth:`ForceSolver.update` takes the new contact
positions and normals (or positions and whole contact frames, or a grasp map) and the
wrench, and :meth:`ForceSolver.solve` runs ``bhm-newton`` (Φ of eq. 17 with
W_p = W_i = I) as one compiled call (:func:`grasp_forces.kernels.tick`): the grasp map
from the contact frames, Newton warm-started from the previous tick, and the acceptance
check of :func:`grasp_forces.solve`, with no allocation. It is the kernel ``solve(...,
method="bhm-newton")`` runs (:mod:`grasp_forces.bhm.compiled`), so both give the same
forces.

Contact frames move continuously: each tangent is carried from the previous tick onto
the new tangent plane (parallel transport), so a rolling contact never jumps at the
default tangent's switch (docs/conventions.md), and the previous forces are mapped into
the new frames through the object frame before they warm-start the tick. Frames given
by the caller (who moves them with the contacts, as the Grasping Force Generator does
with its C_i, docs/motion.md) are used as they are, and so is the previous x in them.

>>> import numpy as np
>>> from grasp_forces.force_solver import ForceSolver
>>> p = 0.05 * np.array([[1, 0, 0], [-0.5, 0.87, 0], [-0.5, -0.87, 0]])
>>> solver = ForceSolver(3, mu=0.8)
>>> solver.update(p, -p / 0.05, [0, 0, 1, 0, 0, 0])
>>> solver.solve().status
'optimal'
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numba import njit

from grasp_forces import kernels as K
from grasp_forces.api import solve
from grasp_forces.grasp import Grasp
from grasp_forces.problem import CHECK_TOL, Solution
from grasp_forces.validation import positive_int, tolerance

#: The inputs the kernel checks, by the index it reports.
_FIELDS = ("positions", "normals", "wrench", "grasp_map")
#: Largest deviation of a given frame from a rotation, |RᵀR − I| entrywise and |det R − 1|.
FRAME_TOL = 1e-9
#: Input modes of a tick: normals (frames made by the solver), given frames, a given grasp map.
_NORMALS, _FRAMES, _MAP = 0, 1, 2
_STATUS = {
    K.OPTIMAL: "optimal",
    K.INFEASIBLE: "infeasible",
    K.MAX_ITER: "max_iter",
    K.ERROR: "error",
}


@dataclass(frozen=True)
class TickResult:
    """One tick's answer: ``x``, ``frames`` and ``wrench`` are views of the solver's arrays,
    valid until its next :meth:`ForceSolver.solve` (copy them to keep them)."""

    status: str
    success: bool
    message: str
    x: np.ndarray
    fun: float
    nit: int
    residual: float
    cone_margin: float
    warm: bool
    solve_time: float
    solver: ForceSolver

    def to_solution(self) -> Solution:
        """The same answer as a :class:`grasp_forces.Solution` (a copy; builds the Grasp)."""
        return self.solver.solution(self)


class ForceSolver:
    """BHM contact forces tick after tick for k contacts of fixed models, μ, μ_t and f_max.

    Parameters
    ----------
    k : int
        Number of contacts.
    model, mu, torsional_mu, f_max
        As :meth:`grasp_forces.Grasp.from_arrays` (a value per contact or one for all).
    tol, max_iter
        Newton's stopping test and iteration limit (those of ``bhm-newton``).
    transport : bool
        Carry each contact's tangent forward from the previous tick (default); False uses
        the default tangent of docs/conventions.md every tick (the frames ``solve()`` uses).
    """

    def __init__(
        self,
        k: int,
        model="pcwf",
        mu=0.5,
        torsional_mu=None,
        f_max=None,
        *,
        tol: float = 1e-8,
        max_iter: int = 50,
        transport: bool = True,
    ):
        k = positive_int(k, "k")
        self._template = Grasp.from_arrays(
            np.eye(3)[np.arange(k) % 3],
            np.eye(3)[np.arange(k) % 3],
            mu,
            model,
            torsional_mu,
            f_max=f_max,
        )  # checks and broadcasts the parameters
        contacts = self._template.contacts
        self.k, self.m = k, self._template.m
        self.models = np.array([K.MODEL_CODES[c.model] for c in contacts], dtype=np.int64)
        self.mu = np.array([c.mu for c in contacts])
        self.mu_t = np.array([c.torsional_mu or 1.0 for c in contacts])
        self.f_max = np.array([math.inf if c.f_max is None else c.f_max for c in contacts])
        self.tol, self.max_iter, self.transport = (
            tolerance(tol),
            positive_int(max_iter, "max_iter"),
            bool(transport),
        )
        self.positions = np.zeros((k, 3))
        self.normals = np.zeros((k, 3))
        self.frames = np.zeros((k, 3, 3))
        self.wrench = np.zeros(6)
        self.G = np.zeros((6, self.m))
        self._G_u = np.zeros((6, K.U * k))
        self._u = np.zeros(K.U * k)
        self._x = np.zeros(self.m)
        self._buffer = np.zeros(K.tick_buffer_size(k))
        self._mode = _NORMALS
        self._ready = False
        self._warm = False

    def update(
        self, positions=None, normals=None, wrench=None, *, frames=None, grasp_map=None
    ) -> None:
        """The new tick's data: contact ``positions`` (k × 3, object frame) with their inward
        ``normals`` (k × 3) or their whole contact ``frames`` (k × 3 × 3 rotations, columns
        x, y and the inward normal), or a ``grasp_map`` (6 × m, contact coordinates of
        docs/conventions.md), and the ``wrench`` (6,); what is not given keeps its previous
        value. Shapes are checked here, finiteness (and that frames are rotations) by the
        solve (a ValueError naming the field either way)."""
        if grasp_map is not None:
            if positions is not None or normals is not None or frames is not None:
                raise ValueError(
                    "grasp_map: give either a grasp map or the contacts' positions, not both"
                )
            self._copy(grasp_map, self.G, "grasp_map")
            self._mode = _MAP
        elif frames is not None:
            if positions is None or normals is not None:
                raise ValueError("frames: give positions and frames together, without normals")
            self._copy(positions, self.positions, "positions")
            self._copy(frames, self.frames, "frames")
            self._mode = _FRAMES
        elif positions is not None or normals is not None:
            if positions is None or normals is None:
                raise ValueError("positions: positions and normals are given together")
            self._copy(positions, self.positions, "positions")
            self._copy(normals, self.normals, "normals")  # normalised by the kernel
            self._mode = _NORMALS
        if wrench is not None:
            self._copy(wrench, self.wrench, "wrench")
        self._ready = True

    @staticmethod
    def _copy(value, into: np.ndarray, name: str) -> None:
        if np.shape(value) != into.shape:
            raise ValueError(f"{name}: expected shape {into.shape}, got {np.shape(value)}")
        try:
            into[...] = value
        except (TypeError, ValueError):
            raise ValueError(f"{name}: expected numbers") from None

    def reset(self) -> None:
        """Forget the previous tick: the next solve starts cold (and from default tangents)."""
        self._warm = False

    def warm_start(self, x) -> None:
        """Start the next solve from ``x`` (m,) in the contact coordinates of the frames that
        solve will use as the previous ones (given frames, or the last tick's)."""
        self._copy(x, self._x, "x")
        self._warm = True

    def solve(self) -> TickResult:
        """Solve this tick, warm-started from the previous one; see :class:`TickResult`."""
        if not self._ready:
            raise ValueError("update: give the contacts and the wrench before the first solve")
        start = time.perf_counter()
        mode = self._mode
        if mode == _FRAMES:
            bad, index = _framed_grasp_map(
                self.positions, self.frames, self.models, self.mu, self.mu_t, self.G, self._G_u
            )
            if bad:
                self._ready = False
                raise ValueError(
                    f"frames[{index}]: must be a rotation (orthonormal, right-handed columns x, y, n)"
                    if bad == _NOT_ROTATION
                    else f"{('positions', 'frames')[bad - 1]}: contains NaN or inf"
                )
        status, nit, fun, residual, margin, cold = K.tick(
            self.positions,
            self.normals,
            self.frames,
            mode != _NORMALS,
            self.models,
            self.mu,
            self.mu_t,
            self.f_max,
            self.wrench,
            self._x,
            self._warm,
            self.transport,
            self.tol,
            self.max_iter,
            True,
            self.G,
            self._G_u,
            self._u,
            self._buffer,
        )
        if status == K.BAD_INPUT:
            self._ready = False
            raise ValueError(f"{_FIELDS[nit]}: contains NaN or inf")
        if status == K.BAD_NORMAL:
            self._ready = False
            raise ValueError(f"normals[{nit}]: must be a non-zero vector")
        if status == K.ERROR and mode != _MAP:
            # G not certified full rank, or a Newton step that failed on it: the general
            # path decides (its range test and certificates), never a bare "error".
            return self._fallback(start)
        code = _STATUS.get(status, "error")
        message = "compiled bhm-newton tick"
        tol = CHECK_TOL * (1.0 + math.sqrt(self.wrench.dot(self.wrench)))
        if code == "optimal" and not (residual <= tol and margin >= -tol):
            code, message = (
                "error",
                f"rejected: residual {residual:.3e}, cone margin {margin:.3e} (tolerance {tol:.1e})",
            )
        elif code != "optimal":
            message = f"compiled bhm-newton tick: {code}"
        self._warm = code == "optimal"
        return TickResult(
            code,
            code == "optimal",
            message,
            self._x,
            fun,
            nit,
            residual,
            margin,
            not cold,
            time.perf_counter() - start,
            self,
        )

    def _grasp(self) -> Grasp:
        """The tick's contacts as a Grasp, in the solver's frames."""
        c = self._template.contacts
        return Grasp.from_arrays(
            self.positions,
            self.frames[:, :, 2],
            [x.mu for x in c],
            [x.model for x in c],
            [x.torsional_mu for x in c],
            tangents=self.frames[:, :, 0],
            f_max=[x.f_max for x in c],
        )

    def _fallback(self, start: float) -> TickResult:
        """A tick the kernel left undecided (G not certified full rank, or a failed Newton
        step): ``solve(...)`` on the Grasp (in the given frames, else the default ones)."""
        if self._mode == _NORMALS:
            for i in range(self.k):
                n0, n1, n2 = self.normals[i]
                K.default_frame(n0, n1, n2, self.frames[i])
        solution = solve(
            self._grasp(), self.wrench, "bhm-newton", tol=self.tol, max_iter=self.max_iter
        )
        self._x[:] = solution.x
        self._warm = solution.success
        return TickResult(
            solution.status,
            solution.success,
            solution.message,
            self._x,
            solution.fun,
            solution.nit,
            solution.residual,
            solution.cone_margin,
            False,
            time.perf_counter() - start,
            self,
        )

    def solution(self, result: TickResult) -> Solution:
        """``result`` (this solver's latest tick) as a :class:`grasp_forces.Solution`."""
        if self._mode == _MAP:
            raise ValueError(
                "grasp_map: a Solution needs contact positions and normals, not a bare grasp map"
            )
        return Solution(
            x=result.x.copy(),
            status=result.status,
            success=result.success,
            message=result.message,
            fun=result.fun,
            nit=result.nit,
            solve_time=result.solve_time,
            method="bhm-newton",
            objective_name="bhm",
            grasp=self._grasp(),
            wrench=self.wrench.copy(),
            info={"start": "warm" if result.warm else "cold"},
        )


#: :func:`_framed_grasp_map`'s verdict on given frames that are not rotations.
_NOT_ROTATION = 3


@njit(cache=True)
def _framed_grasp_map(positions, frames, models, mu, mu_t, G, G_u):
    """G and G_u of given contact frames (:func:`grasp_forces.kernels.grasp_maps`) after checking
    them: (0, 0), or (1, 0) / (2, 0) for a NaN or inf in the positions / frames, or
    (:data:`_NOT_ROTATION`, i) when frame i is not a rotation to :data:`FRAME_TOL`."""
    if not K.finite(positions.ravel()):
        return 1, 0
    if not K.finite(frames.ravel()):
        return 2, 0
    for i in range(frames.shape[0]):
        R = frames[i]
        for a in range(3):
            for b in range(a, 3):
                dot = R[0, a] * R[0, b] + R[1, a] * R[1, b] + R[2, a] * R[2, b]
                if abs(dot - (1.0 if a == b else 0.0)) > FRAME_TOL:
                    return _NOT_ROTATION, i
        det = (
            R[0, 0] * (R[1, 1] * R[2, 2] - R[2, 1] * R[1, 2])
            - R[0, 1] * (R[1, 0] * R[2, 2] - R[2, 0] * R[1, 2])
            + R[0, 2] * (R[1, 0] * R[2, 1] - R[2, 0] * R[1, 1])
        )
        if abs(det - 1.0) > FRAME_TOL:
            return _NOT_ROTATION, i
    K.grasp_maps(positions, frames, models, mu, mu_t, G, G_u)
    return 0, 0
