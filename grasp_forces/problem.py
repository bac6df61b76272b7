"""The force-distribution problem handed to a backend and the solution handed back.

A backend (one module under :mod:`grasp_forces.solvers`) receives a validated
:class:`ForceProblem` and returns a :class:`BackendResult`; :func:`grasp_forces.solve`
turns it into a :class:`Solution`, recomputing residual, cone margin and objective
from x itself, so no backend can report an answer it did not produce.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from grasp_forces.grasp import Grasp

STATUSES = ("optimal", "infeasible", "max_iter", "error")


@dataclass(frozen=True, eq=False)
class ForceProblem:
    """Find x with G x = wrench, every x_i in its friction cone, minimising ``objective``.

    ``weights`` is the m × m symmetric positive-definite W of the ``"min_norm"``
    objective xᵀWx (identity when None). ``warm_start`` is a previous x (or None);
    ``warm_duals`` the dual variables a backend stored in the previous solution's
    ``info["duals"]`` (or None), handed back only to the method that produced them.

    ``G`` and every array here are read-only (the grasp's cached map is shared by every
    solve of that grasp): a backend that wants to transform them works on a copy.
    ``wrench`` is the user's wrench projected onto range(G) when its unreachable part
    is within the acceptance tolerance (see :func:`grasp_forces.solve`).
    """

    grasp: Grasp
    wrench: np.ndarray
    objective: str
    weights: np.ndarray | None = None
    warm_start: np.ndarray | None = None
    warm_duals: np.ndarray | None = None

    def __post_init__(self) -> None:
        for array in (self.wrench, self.weights, self.warm_start, self.warm_duals):
            if isinstance(array, np.ndarray):
                array.setflags(write=False)

    @property
    def G(self) -> np.ndarray:
        """The grasp map, read-only (shared with the grasp's cache)."""
        return self.grasp._grasp_map

    def weight_matrix(self) -> np.ndarray:
        return np.eye(self.grasp.m) if self.weights is None else self.weights


@dataclass
class BackendResult:
    """What a backend returns: its x, its own status and diagnostics.

    ``objective`` is needed only for objectives the library cannot evaluate itself
    (e.g. BHM's Φ). ``exact_cone`` is False for a backend that enforces an outer
    approximation of the cones (its x may lie outside them by design): such a backend
    checks its own constraints, and :func:`grasp_forces.solve` still checks the exact
    cones — an x outside them is never reported "optimal" (see ``Solution.exact_cone``).
    """

    x: np.ndarray
    status: str
    message: str = ""
    iterations: int = 0
    objective: float | None = None
    exact_cone: bool = True
    info: dict = field(default_factory=dict)


@dataclass(eq=False)
class Solution:
    """Result of :func:`grasp_forces.solve`, in the manner of ``scipy.optimize.OptimizeResult``.

    Attributes
    ----------
    x : (m,) array
        Stacked contact-frame coordinates (docs/conventions.md), in contact order.
        All NaN when the problem is infeasible or the backend failed.
    status : {"optimal", "infeasible", "max_iter", "error"}
    success : bool
        ``status == "optimal"``, after the library's own check of residual and the
        **exact** cones (whatever cones the method enforced).
    objective : float
        Objective value at x (NaN when x is NaN).
    residual : float
        ‖G x − wrench‖₂ (N, N·m mixed).
    cone_margin : float
        Smallest signed distance of a contact force inside its cone (N); negative
        when a cone is violated.
    iterations, solve_time, method, objective_name, message : diagnostics.
    info : dict
        Backend-specific extras (e.g. ``history`` for BHM, ``backend`` for cvxpy/qpsolvers).
    exact_cone : bool
        False when the method enforced an *outer* approximation of the cones (``lp`` /
        ``qp`` with ``approximation="outer"``). Its x is then accepted ("optimal") only
        if it also lies in the exact cones — then it is the exact optimum too. Otherwise
        status is ``"error"``, the message starts ``"outer approximation:"``, and x and
        ``objective`` are kept: the objective is still a lower bound on the exact optimum.
    """

    x: np.ndarray
    status: str
    success: bool
    message: str
    objective: float
    residual: float
    cone_margin: float
    iterations: int
    solve_time: float
    method: str
    objective_name: str
    grasp: Grasp = field(repr=False)
    wrench: np.ndarray = field(repr=False)
    info: dict = field(default_factory=dict, repr=False)
    exact_cone: bool = True

    @property
    def nit(self) -> int:
        """Alias of ``iterations`` (scipy.optimize naming)."""
        return self.iterations

    @property
    def contact_forces(self) -> list[np.ndarray]:
        """Per-contact coordinates x_i in the contact frames."""
        return self.grasp.split(self.x)

    @property
    def normal_forces(self) -> np.ndarray:
        return self.x[self.grasp.normal_indices]

    @property
    def object_forces(self) -> np.ndarray:
        """k × 3 contact forces in the object frame."""
        return self.grasp.object_forces(self.x)

    @property
    def object_moments(self) -> np.ndarray:
        """k × 3 soft-finger spin moments in the object frame."""
        return self.grasp.object_moments(self.x)

    def __str__(self) -> str:
        return (
            f"{self.method} ({self.objective_name}): {self.status} — objective {self.objective:.6g}, "
            f"residual {self.residual:.2e}, cone margin {self.cone_margin:.3g} N, "
            f"{self.iterations} it, {self.solve_time * 1e3:.3f} ms"
        )
