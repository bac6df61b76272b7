"""Batch evaluation: N grasps of the same size as arrays, in one compiled loop.

:func:`evaluate` takes N grasps of k contacts each — stacked positions, normals and
friction coefficients, one contact model per contact slot — and returns per grasp the
force-closure verdict and the internal-force margin, the rank and σ_min of the grasp
map and, for a given wrench, the BHM forces (the unique minimiser of the paper's Φ)
and min-Σf_n forces (``margin=False``: the verdict alone, sooner). No Python runs per
grasp: the grasp maps, their ranks and σ_min (an LQ reduction and one-sided Jacobi), the
margins, feasible starts and min-Σf_n forces (a primal–dual interior-point method) and
Newton on Φ are the compiled kernels of :mod:`grasp_forces.batch_kernels`.

The answers are those of the per-grasp API on the same data (tests/grasp_forces/
test_gf_batch.py checks them on random grasps). The compiled Newton works in SI units
without the per-grasp path's scaling and start rules, so a row it cannot solve (a status
other than optimal, typically at loads of 10 kN and more), and a row whose feasibility is
too near the boundary to decide without the per-grasp tolerances, is solved again by the
per-grasp API itself, and the batch reports that answer: :meth:`grasp_forces.Grasp.force_closure`
(the same rank rule and threshold), :meth:`~grasp_forces.Grasp.internal_force_margin`,
:meth:`~grasp_forces.Grasp.sigma_min`, ``solve(..., method="bhm-newton")`` with the
default weights W_p = W_i = I (at the batch's tolerance) and ``solve(...,
objective="min_normal")``.

>>> import numpy as np
>>> from grasp_forces.batch import evaluate
>>> p = 0.05 * np.array([[[1, 0, 0], [-0.5, 0.87, 0], [-0.5, -0.87, 0]]])
>>> result = evaluate(p, -p / 0.05, mu=0.8, wrench=[0, 0, 1, 0, 0, 0])
>>> bool(result.closure[0]), str(result.bhm_status[0])
(True, 'optimal')
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from grasp_forces import batch_kernels as BK
from grasp_forces import kernels as K
from grasp_forces.contact import MODELS

#: Status names of the kernels' codes.
STATUS_NAMES = ("optimal", "infeasible", "max_iter", "error")


@dataclass(frozen=True)
class BatchResult:
    """Per-grasp results of :func:`evaluate` (N rows each; the force arrays only with a wrench).

    Attributes
    ----------
    closure : (N,) bool
        Force closure: rank G = 6 and margin > 1e-9 (MLS Prop. 5.2, as
        :meth:`grasp_forces.Grasp.force_closure`).
    margin : (N,) float
        The internal-force margin max t (:meth:`grasp_forces.Grasp.internal_force_margin`,
        N per unit Σ f_n), to 1e-10 + 1e-7·|t|; −inf when no internal force has Σ f_n = 1;
        NaN where neither the interior-point nor the barrier method converged (the verdict
        is then decided by the rank alone when rank G < 6). With ``margin=False`` the bound
        that proves the verdict (:func:`evaluate`).
    rank : (N,) int
        Numerical rank of G (the package's rank rule).
    sigma_min : (N,) float
        :meth:`grasp_forces.Grasp.sigma_min` (moment-scaled G; 0 when rank G < 6).
    bhm_x, bhm_objective, bhm_status, bhm_iterations
        The BHM forces (m contact coordinates, docs/conventions.md), Φ there, the status
        ("optimal", "infeasible", "max_iter", "error") and the Newton iterations.
    min_normal_x, min_normal_objective, min_normal_status
        Forces minimising Σ f_n (within 1e-8 relative of the optimum), Σ f_n, status.
    """

    closure: np.ndarray
    margin: np.ndarray
    rank: np.ndarray
    sigma_min: np.ndarray
    bhm_x: np.ndarray | None = None
    bhm_objective: np.ndarray | None = None
    bhm_status: np.ndarray | None = None
    bhm_iterations: np.ndarray | None = None
    min_normal_x: np.ndarray | None = None
    min_normal_objective: np.ndarray | None = None
    min_normal_status: np.ndarray | None = None

    def as_dict(self) -> dict[str, np.ndarray]:
        """The arrays by name (those computed)."""
        return {
            f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name) is not None
        }


def _per_contact(value, n: int, k: int, name: str, optional: bool = False) -> np.ndarray:
    """A scalar, (k,) or (N, k) array as (N, k) floats, positive (inf where ``optional`` and None/inf)."""
    if value is None:
        if optional:
            return np.full((n, k), np.inf)
        raise ValueError(f"{name}: required")
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected numbers, got {value!r}") from None
    try:
        array = np.broadcast_to(array, (n, k)).copy()
    except ValueError:
        raise ValueError(
            f"{name}: expected a scalar, ({k},) or ({n}, {k}) array, got shape {array.shape}"
        ) from None
    bad = ~(array > 0.0) | (np.isinf(array) if not optional else np.isnan(array))
    if bad.any():
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(
            f"{name}[{index[0]}, {index[1]}]: must be a finite positive number, got {array[index]!r}"
        )
    return array


def _stacked(value, name: str, shape: tuple | None = None) -> np.ndarray:
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected numbers, got {value!r}") from None
    if shape is None:
        if array.ndim != 3 or array.shape[2] != 3 or array.shape[0] == 0 or array.shape[1] == 0:
            raise ValueError(f"{name}: expected shape (N, k, 3) with N, k ≥ 1, got {array.shape}")
    elif array.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name}: contains NaN or inf")
    return array


def evaluate(
    positions,
    normals,
    mu=0.5,
    model="pcwf",
    torsional_mu=None,
    f_max=None,
    wrench=None,
    *,
    bhm: bool = True,
    min_normal: bool = True,
    margin: bool = True,
) -> BatchResult:
    """Force closure, margins, σ_min and (given ``wrench``) BHM and min-Σf_n forces of N grasps.

    Parameters
    ----------
    positions, normals : (N, k, 3) arrays
        Contact points and inward normals (normalised here) in each grasp's object frame;
        the contact frames are the default ones (docs/conventions.md).
    mu, torsional_mu, f_max : scalar, (k,) or (N, k)
        Friction coefficient, soft-finger μ_t (m; required for ``"sf"``) and normal-force
        limit (N; None or inf: no limit).
    model : str or k names
        The contact model of each contact slot, the same for every grasp.
    wrench : (6,) or (N, 6), optional
        The wrench to balance (object frame); without it no forces are computed.
    bhm, min_normal : bool
        Which forces to compute for the wrench (both by default).
    margin : bool
        False (only without a wrench): the verdict alone — the interior-point method stops
        at the first proof of either side of the threshold, and ``margin`` holds that proof's
        bound: a lower bound > 1e-9 where force closure, else an upper bound ≤ 1e-9 on it.

    Returns
    -------
    BatchResult
        Arrays with one row per grasp; bad input raises ValueError naming the field.
    """
    P = _stacked(positions, "positions")
    n, k = P.shape[:2]
    N = _stacked(normals, "normals", P.shape)
    lengths = np.sqrt(np.einsum("nij,nij->ni", N, N))
    if not (lengths >= 1e-12).all():
        bad = np.argwhere(~(lengths >= 1e-12))[0]
        raise ValueError(f"normals[{bad[0]}, {bad[1]}]: must be a non-zero vector")
    N = N / lengths[..., None]
    names = [model] * k if isinstance(model, str) else list(model)
    if len(names) != k:
        raise ValueError(f"model: expected a name or {k} names, got {len(names)}")
    for i, name in enumerate(names):
        if name not in MODELS:
            raise ValueError(
                f"model[{i}]: unknown contact model {name!r}; choose from {sorted(MODELS)}"
            )
    models = np.array([K.MODEL_CODES[name] for name in names], dtype=np.int64)
    mus = _per_contact(mu, n, k, "mu")
    soft = models == K.SF
    if soft.any():
        mu_t = _per_contact(torsional_mu, n, k, "torsional_mu")
    else:
        mu_t = np.ones((n, k))
    limits = _per_contact(f_max, n, k, "f_max", optional=True)
    forces = wrench is not None
    if forces and not margin:
        raise ValueError(
            "margin: the forces start from the max-margin internal force; pass margin=True"
        )
    W = np.zeros((n, 6))
    if forces:
        w = (
            np.array(wrench, dtype=float)
            if not isinstance(wrench, np.ndarray)
            else wrench.astype(float)
        )
        if w.shape not in ((6,), (n, 6)):
            raise ValueError(f"wrench: expected shape (6,) or ({n}, 6), got {w.shape}")
        if not np.isfinite(w).all():
            raise ValueError("wrench: contains NaN or inf")
        W[:] = w
    m = int(K.X_DIMS[models].sum())
    rank = np.zeros(n, dtype=np.int64)
    margins, sigma_min = np.zeros(n), np.zeros(n)
    shape = (n, m) if forces else (0, m)
    bhm_x, mn_x = np.zeros(shape), np.zeros(shape)
    codes = np.zeros((2, shape[0]), dtype=np.int64)
    bhm_iterations = np.zeros(shape[0], dtype=np.int64)
    bhm_phi, mn_value = np.zeros(shape[0]), np.zeros(shape[0])
    BK.evaluate_batch(
        P,
        N,
        models,
        mus,
        mu_t,
        limits,
        W,
        forces and bhm,
        forces and min_normal,
        not margin,
        rank,
        margins,
        sigma_min,
        bhm_x,
        codes[0],
        bhm_iterations,
        bhm_phi,
        mn_x,
        codes[1],
        mn_value,
    )
    if forces and bhm:
        _resolve_per_grasp(
            codes[0],
            bhm_x,
            bhm_phi,
            bhm_iterations,
            P,
            N,
            names,
            mus,
            mu_t,
            limits,
            W,
            soft,
            method="bhm-newton",
            objective="bhm",
            tol=BK.BHM_FINAL_TOL,
        )
    if forces and min_normal:
        _resolve_per_grasp(
            codes[1],
            mn_x,
            mn_value,
            None,
            P,
            N,
            names,
            mus,
            mu_t,
            limits,
            W,
            soft,
            method="socp",
            objective="min_normal",
        )
    closure = (rank == 6) & (margins > K.CLOSURE_TOL)
    names_array = np.array(STATUS_NAMES)
    with_bhm, with_min_normal = forces and bhm, forces and min_normal
    return BatchResult(
        closure,
        margins,
        rank,
        sigma_min,
        bhm_x if with_bhm else None,
        bhm_phi if with_bhm else None,
        names_array[codes[0]] if with_bhm else None,
        bhm_iterations if with_bhm else None,
        mn_x if with_min_normal else None,
        mn_value if with_min_normal else None,
        names_array[codes[1]] if with_min_normal else None,
    )


def _resolve_per_grasp(
    codes,
    x,
    value,
    iterations,
    P,
    N,
    names,
    mus,
    mu_t,
    limits,
    W,
    soft,
    method: str,
    objective: str,
    **options,
) -> None:
    """Solve the rows whose kernel status is neither optimal nor a proven infeasible with
    ``solve(method, objective, **options)`` and write its answer (x, objective value, status
    code, iterations) into the arrays."""
    from grasp_forces.api import solve
    from grasp_forces.grasp import Grasp

    decided = (STATUS_NAMES.index("optimal"), STATUS_NAMES.index("infeasible"))
    for row in np.flatnonzero(~np.isin(codes, decided)):
        grasp = Grasp.from_arrays(
            P[row],
            N[row],
            mu=mus[row],
            model=names,
            torsional_mu=[float(t) if s else None for t, s in zip(mu_t[row], soft)],
            f_max=[float(f) if np.isfinite(f) else None for f in limits[row]],
        )
        sol = solve(grasp, W[row], method=method, objective=objective, **options)
        status = str(sol.status) if str(sol.status) in STATUS_NAMES else "error"
        codes[row] = STATUS_NAMES.index(status)
        x[row] = sol.x if np.all(np.isfinite(sol.x)) else np.nan
        value[row] = sol.fun if sol.success else np.nan
        if iterations is not None:
            iterations[row] = sol.nit
