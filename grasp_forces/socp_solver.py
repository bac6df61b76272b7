"""A per-tick ``socp`` solver for control loops, in the manner of OSQP's setup/update/solve.

:class:`SocpSolver` holds one Clarabel solver for a grasp's structure (its contact models
and which contacts have an f_max: the sparsity pattern of the conic data). Each tick
:meth:`SocpSolver.update` takes the wrench and, when the contacts moved, a new
:class:`~grasp_forces.Grasp` of the same structure; :meth:`SocpSolver.solve` writes the
new values into Clarabel's copy of the data (``DefaultSolver.update``: b, and A or P
only when they changed) and re-solves, skipping the set-up of a fresh solver. The
problem, its units and the acceptance test are those of ``solve(grasp, wrench, "socp",
objective)`` (:func:`grasp_forces.api.working_problem`, :func:`grasp_forces.api.checked`),
so the answer is accepted on the same terms; the iterates differ from a fresh solver's by
round-off only (Clarabel keeps the equilibration of the first data it was given).

>>> import numpy as np
>>> from grasp_forces import Grasp
>>> from grasp_forces.socp_solver import SocpSolver
>>> p = 0.05 * np.array([[1, 0, 0], [-0.5, 0.87, 0], [-0.5, -0.87, 0]])
>>> solver = SocpSolver(Grasp.from_arrays(p, -p / 0.05, mu=0.8))
>>> solver.update([0, 0, 1, 0, 0, 0])
>>> solver.solve().status
'optimal'
"""

from __future__ import annotations

import math
import time
from typing import NamedTuple

import clarabel
import numpy as np

from grasp_forces.api import (
    Working,
    checked,
    objective_value,
    scaled_weights,
    unreachable_result,
    working_problem,
)
from grasp_forces.conic import clarabel_result, settings, upper_csc
from grasp_forces.grasp import Grasp
from grasp_forces.problem import BackendResult, Solution
from grasp_forces.scaling import Scaling
from grasp_forces.solvers.socp import SOCPData
from grasp_forces.validation import (
    choice,
    finite_vector,
    positive_int,
    spd_weights,
    tolerance,
)

OBJECTIVES = ("min_normal", "min_norm")


class SocpResult(NamedTuple):
    """One tick's answer; ``x`` is a view of the solver's array, valid until its next
    :meth:`SocpSolver.solve` (copy it to keep it)."""

    status: str
    success: bool
    message: str
    x: np.ndarray
    fun: float
    nit: int
    solve_time: float
    grasp: Grasp
    wrench: np.ndarray
    objective: str

    def to_solution(self) -> Solution:
        """The same answer as a :class:`grasp_forces.Solution` (a copy of x)."""
        return Solution(
            x=self.x.copy(),
            status=self.status,
            success=self.success,
            message=self.message,
            fun=self.fun,
            nit=self.nit,
            solve_time=self.solve_time,
            method="socp",
            objective_name=self.objective,
            grasp=self.grasp,
            wrench=self.wrench.copy(),
            info={"backend": "clarabel"},
        )


class SocpSolver:
    """min Σ f_n (``"min_normal"``) or xᵀWx (``"min_norm"``) over the exact friction cones,
    tick after tick, for grasps of one structure.

    Parameters
    ----------
    grasp : Grasp
        The first tick's grasp; later grasps (:meth:`update`) must have the same contact
        models and the same contacts with an f_max (μ, μ_t, f_max and the frames may change).
    objective : str
    weights : array, optional
        W of ``"min_norm"`` (an m-vector or an m × m SPD matrix), fixed for the solver.
    tol, max_iter
        Clarabel's tolerances and iteration limit (those of ``socp``).
    """

    def __init__(
        self,
        grasp: Grasp,
        objective: str = "min_normal",
        *,
        weights=None,
        tol: float = 1e-9,
        max_iter: int = 200,
    ):
        if not isinstance(grasp, Grasp):
            raise ValueError(f"grasp: expected a Grasp, got {type(grasp).__name__}")
        self.objective = choice(objective, "objective", OBJECTIVES)
        if weights is not None and objective != "min_norm":
            raise ValueError(
                f"weights: only the 'min_norm' objective takes weights, not {objective!r}"
            )
        self.weights = spd_weights(weights, grasp.m)
        self.tol, self.max_iter = tolerance(tol), positive_int(max_iter, "max_iter")
        self.grasp = grasp
        self.wrench: np.ndarray | None = None
        self._x = np.empty(grasp.m)
        self._solver: clarabel.DefaultSolver | None = None  # built on the first solve
        self._A_of: Grasp | None = None  # the working grasp whose A (and q) Clarabel holds
        self._P_of: Scaling | None = None  # the units its P was built for
        self._P_nnz = 0
        self._b = np.zeros(0)  # Clarabel's b for the working grasp it holds

    def update(self, wrench=None, *, grasp: Grasp | None = None) -> None:
        """The new tick's ``wrench`` (6,) and/or ``grasp``; what is not given is kept."""
        if grasp is not None:
            if not isinstance(grasp, Grasp):
                raise ValueError(f"grasp: expected a Grasp, got {type(grasp).__name__}")
            if grasp.cones.key != self.grasp.cones.key:
                raise ValueError(
                    "grasp: its contact models or f_max limits differ from the solver's grasp"
                )
            self.grasp = grasp
        if wrench is not None:
            self.wrench = finite_vector(wrench, 6, "wrench")
            self.wrench.setflags(write=False)

    def solve(self) -> SocpResult:
        """Solve this tick (see :class:`SocpResult`)."""
        if self.wrench is None:
            raise ValueError("wrench: give a wrench (update) before the first solve")
        start = time.perf_counter()
        grasp, wrench, m = self.grasp, self.wrench, self.grasp.m
        work = working_problem(grasp, wrench, self.objective, True)
        result = self._clarabel(work) if work.reachable else unreachable_result(work, m)
        x, status, message = checked(result, work)
        self._x[:] = x
        fun = objective_value(grasp, self.objective, self.weights, self._x)
        return SocpResult(
            status,
            status == "optimal",
            message,
            self._x,
            math.nan if fun is None else fun,
            result.nit,
            time.perf_counter() - start,
            grasp,
            wrench,
            self.objective,
        )

    def _P(self, work: Working):
        """The upper triangle of 2W in the working units (Clarabel's zero P for ``"min_normal"``)."""
        data = work.grasp.derived("socp", SOCPData)
        if self.objective != "min_norm":
            return data.P_zero
        W = scaled_weights(self.weights, self.objective, work)
        return data.P_identity if W is None else upper_csc(2.0 * W)

    def _clarabel(self, work: Working) -> BackendResult:
        """Clarabel on the working problem, its data updated in place."""
        units = work.scaling  # P depends on the units of x only (None: as given)
        solver = self._solver
        try:
            if (
                solver is not None
                and work.grasp is self._A_of
                and (self.objective == "min_normal" or units == self._P_of)
            ):  # the common tick: only the wrench rows of b change
                self._b[:6] = work.target
                solver.update(b=self._b)
            else:
                solver = self._load(work, units)
            solution = solver.solve()
        except BaseException as exc:  # Clarabel raises a pyo3 PanicException (a BaseException)
            if isinstance(exc, (KeyboardInterrupt, SystemExit)):
                raise
            self._solver = None  # set up afresh next tick
            return BackendResult(np.full(work.grasp.m, np.nan), "error", f"Clarabel failed: {exc}")
        return clarabel_result(solution, work.grasp.m)

    def _load(self, work: Working, units: Scaling | None) -> clarabel.DefaultSolver:
        """A new working grasp or new units: their data written into Clarabel's, or a solver
        set up (the first tick, after a failure, or when P's sparsity changed)."""
        data = work.grasp.derived("socp", SOCPData)
        self._b = b = data.b.copy()
        b[:6] = work.target
        changes: dict = {"b": b}
        if work.grasp is not self._A_of:
            changes["A"] = data.A.data
        if self._solver is None or (self.objective == "min_norm" and units != self._P_of):
            P = self._P(work)
            if self._solver is not None and P.nnz != self._P_nnz:
                self._solver = None
            changes["P"], self._P_nnz = P, P.nnz
        if self._solver is None:
            q = data.q_normal if self.objective == "min_normal" else data.q_zero
            self._solver = clarabel.DefaultSolver(
                changes["P"],
                q,
                data.A,
                b,
                data.cones,
                settings(self.tol, self.max_iter, False, False),
            )
        else:
            if "P" in changes:
                changes["P"] = changes["P"].data
            self._solver.update(**changes)
        self._A_of, self._P_of = work.grasp, units
        return self._solver
