"""What the per-tick solvers (:class:`grasp_forces.socp_solver.SocpSolver`,
:class:`grasp_forces.qp_solver.QpSolver`) share: their :meth:`TickSolver.update`, and one
tick's answer, light to build, converted to a :class:`grasp_forces.Solution` on demand."""

from __future__ import annotations

import math

import numpy as np

from grasp_forces.api import objective_value, units_note
from grasp_forces.grasp import Grasp
from grasp_forces.problem import Solution
from grasp_forces.validation import finite_vector


class TickSolver:
    """The update half of a per-tick solver: the tick's ``grasp`` and ``wrench``."""

    grasp: Grasp
    wrench: np.ndarray | None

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


class LazyTickResult:
    """``status``, ``success``, ``x`` (a view of the solver's array, valid until its next
    ``solve()``: copy it to keep it), ``nit``, ``solve_time``, the tick's ``grasp`` and
    ``wrench``; ``message`` and ``fun`` are computed when read.

    ``solver`` provides ``objective``, ``weights``, ``method``, ``backend`` and
    ``exact_cone``; ``why`` is (the acceptance test's message, the units the tick was
    solved in or None). (The compiled :class:`grasp_forces.force_solver.ForceSolver` returns
    its :class:`~grasp_forces.force_solver.TickResult`, with the acceptance quantities the
    kernel computed anyway.)"""

    __slots__ = ("_solver", "_why", "grasp", "nit", "solve_time", "status", "wrench", "x")

    def __init__(self, status, x, nit, solve_time, grasp, wrench, solver, why):
        self.status, self.x, self.nit, self.solve_time = status, x, nit, solve_time
        self.grasp, self.wrench, self._solver, self._why = grasp, wrench, solver, why

    @property
    def objective(self) -> str:
        return self._solver.objective

    @property
    def success(self) -> bool:
        return self.status == "optimal"

    @property
    def message(self) -> str:
        """The acceptance test's message, and the units the tick was solved in."""
        message, scaling = self._why
        return message if scaling is None else message + units_note(scaling)

    @property
    def fun(self) -> float:
        """The objective at x (the solver's weights for ``"min_norm"``); NaN without an x."""
        solver = self._solver
        value = objective_value(self.grasp, solver.objective, solver.weights, self.x)
        return math.nan if value is None else value

    def to_solution(self) -> Solution:
        """The same answer as a :class:`grasp_forces.Solution` (a copy of x)."""
        solver = self._solver
        return Solution(
            x=self.x.copy(),
            status=self.status,
            success=self.success,
            message=self.message,
            fun=self.fun,
            nit=self.nit,
            solve_time=self.solve_time,
            method=solver.method,
            objective_name=solver.objective,
            grasp=self.grasp,
            wrench=self.wrench.copy(),
            info={"backend": solver.backend},
            exact_cone=solver.exact_cone,
        )
