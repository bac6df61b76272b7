"""The force-distribution problem handed to a backend, the result it hands back, and the
solution the user gets.

A backend (one module under :mod:`grasp_forces.solvers`) receives a validated
:class:`ForceProblem` and returns a :class:`BackendResult`; :func:`grasp_forces.solve`
checks it and returns an immutable :class:`Solution`, whose residual and cone margin are
computed from its own grasp, wrench and x, so no backend can report an answer it did not
produce. :data:`CHECK_TOL` and :func:`acceptance_tol` are the acceptance rule both sides
share (docs/grasp_forces.md, "The verification rule").
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from grasp_forces.validation import norm

if TYPE_CHECKING:
    from grasp_forces.grasp import Grasp

STATUSES = ("optimal", "infeasible", "max_iter", "time_limit", "error")

#: Relative tolerance of the library's own acceptance check of every returned x:
#: ‖Gx − w‖ and the distance of each contact force to its cone must both be
#: ≤ CHECK_TOL · (1 + ‖w‖) (in the units of the problem after nondimensionalisation;
#: docs/grasp_forces.md, "Scale").
CHECK_TOL = 1e-6


def acceptance_tol(wrench: np.ndarray) -> float:
    """The absolute tolerance of the acceptance check for ``wrench``: CHECK_TOL · (1 + ‖w‖)."""
    return CHECK_TOL * (1.0 + norm(wrench))


@dataclass(frozen=True, eq=False, init=False)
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

    def __init__(
        self,
        grasp: Grasp,
        wrench: np.ndarray,
        objective: str,
        weights: np.ndarray | None = None,
        warm_start: np.ndarray | None = None,
        warm_duals: np.ndarray | None = None,
    ) -> None:
        # Frozen: the fields are set in one update of the instance dict (the generated
        # __init__ sets each through object.__setattr__, a cost on every solve); the
        # optional arrays are tested one by one (None on the common solve).
        if isinstance(wrench, np.ndarray):
            wrench.setflags(write=False)
        if weights is not None and isinstance(weights, np.ndarray):
            weights.setflags(write=False)
        if warm_start is not None and isinstance(warm_start, np.ndarray):
            warm_start.setflags(write=False)
        if warm_duals is not None and isinstance(warm_duals, np.ndarray):
            warm_duals.setflags(write=False)
        self.__dict__.update(
            grasp=grasp,
            wrench=wrench,
            objective=objective,
            weights=weights,
            warm_start=warm_start,
            warm_duals=warm_duals,
        )

    @property
    def G(self) -> np.ndarray:
        """The grasp map, read-only (shared with the grasp's cache)."""
        return self.grasp.G

    def weight_matrix(self) -> np.ndarray:
        return np.eye(self.grasp.m) if self.weights is None else self.weights


@dataclass
class BackendResult:
    """What a backend (or one of the library's inner solvers) returns: x, status, diagnostics.

    The fields follow ``scipy.optimize.OptimizeResult``: ``x``, ``status`` (one of
    :data:`STATUSES`), ``message``, ``nit`` (iterations) and ``fun`` — the objective
    value, needed only for objectives the library cannot evaluate itself (e.g. BHM's Φ).
    ``exact_cone`` is False for a backend that enforces an outer approximation of the
    cones (its x may lie outside them by design): such a backend checks its own
    constraints, and :func:`grasp_forces.solve` still checks the exact cones — an x
    outside them is never reported "optimal" (see ``Solution.exact_cone``).
    """

    x: np.ndarray
    status: str
    message: str = ""
    nit: int = 0
    fun: float | None = None
    exact_cone: bool = True
    info: dict = field(default_factory=dict)


def residual_norm(grasp: Grasp, wrench: np.ndarray, x: np.ndarray) -> float:
    """‖G x − w‖₂ (N and N·m mixed; NaN when x is)."""
    return norm(grasp.G.dot(x) - wrench)


def accept(
    result: BackendResult, tol: float, residual: float, margin: float, force: float
) -> tuple[str, str]:
    """The library's acceptance test: (status, message) of a backend's answer, "optimal" only
    when x satisfies G x = w and lies in the exact cones (docs/grasp_forces.md, "The
    verification rule").

    ``residual`` (‖Gx − w‖), ``margin`` (:meth:`Grasp.cone_margin`) and ``tol``
    (:func:`acceptance_tol`) are in the units the backend solved in, ``force`` N per force
    unit (1 unless nondimensionalised): violations are reported in N."""
    return verdict(
        result.status, str(result.message), result.exact_cone, tol, residual, margin, force
    )


def verdict(
    status: str,
    message: str,
    exact_cone: bool,
    tol: float,
    residual: float,
    margin: float,
    force: float,
) -> tuple[str, str]:
    """:func:`accept` on a backend's (status, message, exact_cone) given as values."""
    if status not in STATUSES:
        return "error", f"backend returned unknown status {status!r}: {message}"
    if status != "optimal":
        return status, message
    if not residual <= tol:  # NaN fails too
        return "error", f"{message}; rejected: residual ‖Gx − w‖ = {residual:.3e} > {tol:.1e}"
    if not margin >= -tol:
        if not exact_cone:  # an outer relaxation's optimum outside the exact cones
            return "error", (
                f"outer approximation: x leaves the exact friction cones by {-margin * force:.3e} N "
                f"(its objective is a lower bound on the exact optimum); {message}"
            )
        return "error", f"{message}; rejected: friction cone violated by {-margin * force:.3e} N"
    return status, message


@dataclass(frozen=True, eq=False, init=False)
class Solution:
    """Result of :func:`grasp_forces.solve`, immutable, in the manner of ``scipy.optimize.OptimizeResult``.

    Attributes
    ----------
    x : (m,) array, read-only
        Stacked contact-frame coordinates (docs/conventions.md), in contact order.
        All NaN when the problem is infeasible or the backend failed.
    status : {"optimal", "infeasible", "max_iter", "time_limit", "error"}
        What to do on each: docs/grasp_forces.md, "What to do on each status".
    success : bool
        ``status == "optimal"``, after the library's own check of the residual and the
        **exact** cones (whatever cones the method enforced).
    message : str
    fun : float
        Objective value at x (NaN when x is NaN); ``objective_name`` says which objective.
    nit : int
        Iterations of the backend.
    solve_time, method : diagnostics (seconds; the method's registered name).
    grasp, wrench : the problem as given (``wrench`` read-only).
    info : dict
        Backend-specific extras (e.g. ``history`` for BHM, ``backend`` for cvxpy/qpsolvers).
    exact_cone : bool
        False when the method enforced an *outer* approximation of the cones (``lp`` /
        ``qp`` with ``approximation="outer"``). Its x is then accepted ("optimal") only
        if it also lies in the exact cones — then it is the exact optimum too. Otherwise
        status is ``"error"``, the message starts ``"outer approximation:"``, and x and
        ``fun`` are kept: the objective is still a lower bound on the exact optimum.

    ``residual`` and ``cone_margin`` are computed from ``grasp``, ``wrench`` and ``x``
    on first access.
    """

    x: np.ndarray
    status: str
    success: bool
    message: str
    fun: float
    nit: int
    solve_time: float
    method: str
    objective_name: str
    grasp: Grasp = field(repr=False)
    wrench: np.ndarray = field(repr=False)
    info: dict = field(default_factory=dict, repr=False)
    exact_cone: bool = True

    def __init__(
        self,
        x: np.ndarray,
        status: str,
        success: bool,
        message: str,
        fun: float,
        nit: int,
        solve_time: float,
        method: str,
        objective_name: str,
        grasp: Grasp,
        wrench: np.ndarray,
        info: dict | None = None,
        exact_cone: bool = True,
    ) -> None:
        x.setflags(write=False)
        if wrench.flags.writeable:  # solve() hands it over read-only already
            wrench.setflags(write=False)
        fields = self.__dict__  # frozen: the instance dict written directly (see ForceProblem)
        fields["x"] = x
        fields["status"] = status
        fields["success"] = success
        fields["message"] = message
        fields["fun"] = fun
        fields["nit"] = nit
        fields["solve_time"] = solve_time
        fields["method"] = method
        fields["objective_name"] = objective_name
        fields["grasp"] = grasp
        fields["wrench"] = wrench
        fields["info"] = {} if info is None else info
        fields["exact_cone"] = exact_cone

    @cached_property
    def residual(self) -> float:
        """‖G x − wrench‖₂ for the wrench as given (N, N·m mixed)."""
        return residual_norm(self.grasp, self.wrench, self.x)

    @cached_property
    def cone_margin(self) -> float:
        """Smallest signed Euclidean distance of a contact force inside its cone (N), negative
        outside (:meth:`grasp_forces.Grasp.cone_margin`); NaN when x is."""
        return self.grasp.cone_margin(self.x)

    @property
    def objective(self) -> float:
        """Deprecated alias of :attr:`fun`."""
        warnings.warn(
            "Solution.objective is deprecated; use Solution.fun", DeprecationWarning, stacklevel=2
        )
        return self.fun

    @property
    def iterations(self) -> int:
        """Deprecated alias of :attr:`nit`."""
        warnings.warn(
            "Solution.iterations is deprecated; use Solution.nit", DeprecationWarning, stacklevel=2
        )
        return self.nit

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
            f"{self.method} ({self.objective_name}): {self.status} — objective {self.fun:.6g}, "
            f"residual {self.residual:.2e}, cone margin {self.cone_margin:.3g} N, "
            f"{self.nit} it, {self.solve_time * 1e3:.3f} ms"
        )
