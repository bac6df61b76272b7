"""``cosam bench solvers``: every registered method and backend on the same random grasps, in one run.

For each method × option variant (:func:`variants`) × objective it supports × contact
model × k, the benchmark solves seeded random force-closure grasps
(:mod:`benchmarks.grasps`), each for a short sequence of nearby wrenches: cold (no
start) and, for methods that use one, warm-started from the previous wrench's
solution, as a controller would. Per cell it records the median and quartiles of
``solve_time``, the median iterations, the worst residual ‖Gx − w‖ and cone violation
of the successful solves, and the relative objective gap to a tight-tolerance
reference of the same objective (:data:`REFERENCES`), solved by a different method
than the headline one (``bhm`` is checked against the SDP, not against bhm-newton).
References are solved lazily, once per grasp and wrench actually sampled, and cached.

Every variant must solve every instance (they are all force-closure grasps with a
feasible load) except the backends of :data:`KNOWN_FLAKY`, each with its reason;
:func:`failures` says what a record violates and :func:`never_solved` which allowlisted
variant solved nothing in a whole run.

Slow variants are capped: once a variant's median solve time exceeds
``Settings.cap_s`` at some k, larger k are skipped for it and listed as capped (as is a
variant whose backend raises, from that k on).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from benchmarks.grasps import random_grasp, supports_closure, wrench_sequence
from benchmarks.projection import PROJECTIONS
from benchmarks.report import quartiles
from grasp_forces import CHECK_TOL, Grasp, MethodInfo, available_methods, solve
from grasp_forces.bhm import structure

#: Tight-tolerance reference per objective: (method, options).
REFERENCES: dict[str, tuple[str, dict[str, Any]]] = {
    "min_normal": ("socp", {"tol": 1e-12, "max_iter": 500}),
    "min_norm": ("socp", {"tol": 1e-12, "max_iter": 500}),
    # Independent of bhm/bhm-newton: the SDP of Φ by Clarabel. tol passed explicitly (sdp's default may
    # change): at 1e-12 Clarabel ends optimal_inaccurate on every grasp tried, at 1e-10 on none (k = 2–32,
    # agreeing with bhm-newton at tol 1e-12 to ≤ 1.2e-10 relative); 20–400 ms a solve.
    "bhm": ("sdp", {"solver": "CLARABEL", "tol": 1e-10, "max_iter": 500}),
}
#: Variants allowed to fail some solves of these force-closure instances, and why:
#: (label, objective or None for all) → reason. Their successful solves are still checked, and
#: each must solve something in a run (:func:`never_solved`). Every other variant must solve all.
KNOWN_FLAKY = {
    (
        "qp/osqp",
        "min_norm",
    ): "first-order OSQP stops at max_iter or inaccurate on badly conditioned SF pyramids "
    "(docs/grasp_forces.md, 'qp tolerances')",
    (
        "qp/proxqp",
        "min_norm",
    ): "ProxQP reports PROXQP_PRIMAL_INFEASIBLE on some feasible SF pyramids",
    (
        "qp/ecos",
        "min_norm",
    ): "ECOS through qpsolvers ends 'inaccurate results' (exit 10) or OUTCONE (-3) on some "
    "SF pyramids",
    ("qp/highs", "min_norm"): "HiGHS' QP fails a few SF pyramids (1/10 of a full-run cell)",
    (
        "socp/cvxpy-ecos",
        "min_norm",
    ): "ECOS ends min_norm optimal_inaccurate on some grasps (9–17 of the 120 test "
    "problems at tol 1e-9, docs/grasp_forces.md), which is not accepted",
    ("sdp/scs", None): "first-order SCS misses its tolerances (optimal_inaccurate) on most SDPs",
}
#: The socp solvers reachable through cvxpy, and the sdp solvers, when installed.
CVXPY_SOCP_SOLVERS = ("CLARABEL", "ECOS", "SCS")
CVXPY_SDP_SOLVERS = ("CLARABEL", "SCS")
#: Methods whose options select an l × l (l = n², n = size of P) dense projection.
DENSE_PROJECTIONS = ("direct", "block")


@dataclass(frozen=True)
class Variant:
    """One way of solving: a method, its objective and the options that select a backend."""

    method: str
    objective: str
    backend: str
    options: tuple[tuple[str, object], ...]
    warm_start: bool
    exact_cone: bool

    @property
    def label(self) -> str:
        return f"{self.method}/{self.backend}" if self.backend else self.method

    @property
    def kwargs(self) -> dict:
        return dict(self.options)


@dataclass(frozen=True)
class Settings:
    """Sizes and budgets of one run.

    ks, models: the grid; grasps: random grasps per cell; wrenches: wrenches per grasp
    (consecutive ones a small step apart); cell_s: sampling of a cell stops after this
    much solve time (with at least ``min_samples``); cap_s: a variant whose median
    exceeds it at some k is skipped at larger k; dense_bytes: largest l × l matrix a
    dense BHM projection may form.
    """

    ks: tuple[int, ...] = (2, 3, 4, 6, 8, 12, 16, 24, 32)
    models: tuple[str, ...] = ("pcwf", "sf")
    grasps: int = 4
    wrenches: int = 6
    cell_s: float = 1.5
    cap_s: float = 0.1
    min_samples: int = 3
    dense_bytes: float = 2.5e8
    seed: int = 0
    methods: tuple[str, ...] | None = None

    @classmethod
    def quick(cls, **changes) -> Settings:
        base: dict[str, Any] = {
            "ks": (3, 6),
            "grasps": 2,
            "wrenches": 3,
            "cell_s": 0.3,
            "cap_s": 0.05,
            "min_samples": 2,
        }
        return cls(**(base | changes))


def _installed_cvxpy() -> set[str]:
    import cvxpy

    return set(cvxpy.installed_solvers())


def _backends(info: MethodInfo) -> list[tuple[str, dict]]:
    """(backend name, options) of every installed backend of a method; [("", {})] for one-backend methods."""
    options = set(info.options)
    if info.name == "socp" and "backend" in options:
        cvx = [s for s in CVXPY_SOCP_SOLVERS if s in _installed_cvxpy()]
        return [("clarabel", {})] + [
            (f"cvxpy-{s.lower()}", {"backend": "cvxpy", "cvxpy_solver": s}) for s in cvx
        ]
    if info.name == "qp" and "solver" in options:
        import qpsolvers

        return [(s, {"solver": s}) for s in sorted(qpsolvers.available_solvers)]
    if info.name == "sdp" and "solver" in options:
        return [(s.lower(), {"solver": s}) for s in CVXPY_SDP_SOLVERS if s in _installed_cvxpy()]
    if "projection" in options:  # the flow in the barrier metric, and the paper's per projection
        frobenius = [(p, {"metric": "frobenius", "projection": p}) for p in PROJECTIONS]
        return [("barrier", {})] + frobenius
    return [("", {})]


def _exact_cone(info: MethodInfo) -> bool:
    """Whether the method works with the exact cones (not a friction pyramid)."""
    return "facets" not in info.options


def variants(methods: tuple[str, ...] | None = None) -> list[Variant]:
    """Every registered method (or those named) × installed backend × supported objective."""
    registered = available_methods()
    unknown = set(methods or ()) - set(registered)
    if unknown:
        raise ValueError(
            f"--methods: unknown method(s) {sorted(unknown)}; registered: {sorted(registered)}"
        )
    out = []
    for name, info in registered.items():
        if methods and name not in methods:
            continue
        for backend, options in _backends(info):
            for objective in info.objectives:
                out.append(
                    Variant(
                        name,
                        objective,
                        backend,
                        tuple(sorted(options.items())),
                        info.warm_start,
                        _exact_cone(info),
                    )
                )
    return out


def flaky_reason(record: dict) -> str | None:
    """Why the record's variant is allowed to fail some solves (:data:`KNOWN_FLAKY`); None if it is not."""
    return KNOWN_FLAKY.get((record["label"], record["objective"])) or KNOWN_FLAKY.get(
        (record["label"], None)
    )


def _reference_value(
    grasp: Grasp, wrench: np.ndarray, method: str, objective: str, options: dict
) -> float:
    """The reference objective value, NaN when the reference solve fails or raises."""
    try:
        sol = solve(grasp, wrench, method, objective, **options)
    except Exception:  # noqa: BLE001 (a broken reference leaves the gaps unknown, not the run aborted)
        return math.nan
    return sol.fun if sol.success else math.nan


@dataclass
class Instances:
    """The grasps and wrench sequences of one (k, model) cell, shared by every variant."""

    k: int
    model: str
    grasps: list[Grasp]
    wrenches: list[np.ndarray]
    references: dict[tuple[str, int, int], float] = field(default_factory=dict)

    @classmethod
    def draw(cls, k: int, model: str, settings: Settings) -> Instances:
        rng = np.random.default_rng([settings.seed, k, settings.models.index(model)])
        grasps = [random_grasp(rng, k, model) for _ in range(settings.grasps)]
        return cls(k, model, grasps, [wrench_sequence(rng, settings.wrenches) for _ in grasps])

    def reference(self, objective: str, g: int, j: int) -> float:
        """The reference objective of grasp g's wrench j, solved on first use and cached (NaN where no
        reference method is installed or its solve failed: a failure of the records that need it)."""
        key = (objective, g, j)
        if key not in self.references:
            method, options = REFERENCES.get(objective, (None, {}))
            self.references[key] = (
                _reference_value(self.grasps[g], self.wrenches[g][j], method, objective, options)
                if method in available_methods()
                else math.nan
            )
        return self.references[key]


@dataclass
class Samples:
    """Per-solve measurements of one cell."""

    time: list[float] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)
    residual: list[float] = field(default_factory=list)
    residual_rel: list[float] = field(default_factory=list)
    cone_violation: list[float] = field(default_factory=list)
    gap: list[float] = field(default_factory=list)
    success: list[bool] = field(default_factory=list)
    reference_failed: int = 0

    def add(self, sol, reference: float, wrench: np.ndarray) -> None:
        """One solve; ``residual_rel`` and the cone violation relative to 1 + ‖w‖, the library's scale."""
        self.time.append(sol.solve_time)
        self.success.append(bool(sol.success))
        if sol.success:
            self.iterations.append(sol.nit)
            scale = 1.0 + float(np.linalg.norm(wrench))
            self.residual.append(sol.residual)
            self.residual_rel.append(sol.residual / scale)
            self.cone_violation.append(max(0.0, -sol.cone_margin) / scale)
            if math.isfinite(reference) and reference:
                self.gap.append((sol.fun - reference) / abs(reference))
            else:
                self.reference_failed += 1


def _too_large(variant: Variant, instances: Instances, settings: Settings) -> bool:
    """A dense BHM projection of an l × l matrix beyond ``settings.dense_bytes`` (l = n², n = size of P)."""
    if dict(variant.options).get("projection") not in DENSE_PROJECTIONS:
        return False
    n = structure(instances.grasps[0].contacts).n
    return 8.0 * n**4 > settings.dense_bytes


def measure(
    variant: Variant, instances: Instances, settings: Settings
) -> tuple[Samples, Samples | None]:
    """(cold, warm) samples of one cell; warm is None for methods that take no start.

    Each grasp's first wrench is solved untimed (it fills the per-grasp and per-structure
    caches and starts the warm chain); then the wrenches are visited in order, grasp by
    grasp within each, cold and warm-started from that grasp's previous solution. Sampling
    stops once ``cell_s`` of solve time is spent and ``min_samples`` cold solves are taken.
    """
    cold, warm = Samples(), (Samples() if variant.warm_start else None)
    kwargs = variant.kwargs
    previous: dict[int, Any] = {}
    spent = 0.0
    with warnings.catch_warnings():  # cvxpy's "may be inaccurate": the status and the record say so
        warnings.simplefilter("ignore", UserWarning)
        for j in range(1, len(instances.wrenches[0])):
            for g, (grasp, ws) in enumerate(zip(instances.grasps, instances.wrenches)):
                if g not in previous:
                    previous[g] = solve(grasp, ws[0], variant.method, variant.objective, **kwargs)
                    spent += previous[g].solve_time
                sol = solve(grasp, ws[j], variant.method, variant.objective, **kwargs)
                reference = instances.reference(variant.objective, g, j)
                cold.add(sol, reference, ws[j])
                spent += sol.solve_time
                if warm is not None:
                    sol = solve(
                        grasp,
                        ws[j],
                        variant.method,
                        variant.objective,
                        warm_start=previous[g],
                        **kwargs,
                    )
                    warm.add(sol, reference, ws[j])
                    previous[g] = sol
                    spent += sol.solve_time
                if spent > settings.cell_s and len(cold.time) >= settings.min_samples:
                    return cold, warm
    return cold, warm


def _max(values: list[float]) -> float:
    return float(max(values)) if values else math.nan


def record(variant: Variant, instances: Instances, samples: Samples, warm: bool) -> dict:
    """The JSON record of one cell (times in s; gap relative, signed: > 0 is worse than the reference)."""
    q1, median, q3 = quartiles(samples.time)
    gaps = [abs(g) for g in samples.gap if math.isfinite(g)]
    return {
        "method": variant.method,
        "backend": variant.backend,
        "label": variant.label,
        "objective": variant.objective,
        "options": variant.kwargs,
        "k": instances.k,
        "model": instances.model,
        "warm": warm,
        "exact_cone": variant.exact_cone,
        "samples": len(samples.time),
        "success_rate": float(np.mean(samples.success)) if samples.success else math.nan,
        "median_time_s": float(median),
        "q1_time_s": float(q1),
        "q3_time_s": float(q3),
        "iqr_time_s": float(q3 - q1),
        "iterations": float(np.median(samples.iterations)) if samples.iterations else math.nan,
        "residual": _max(samples.residual),
        "residual_rel": _max(samples.residual_rel),
        "cone_violation": _max(samples.cone_violation),
        "objective_gap": float(np.median(samples.gap)) if gaps else math.nan,
        "objective_gap_max": _max(gaps),
        "reference": REFERENCES.get(variant.objective, (None,))[0],
        "reference_failed": samples.reference_failed,
    }


@dataclass
class Result:
    """Everything a run produced: its records, what was capped, the settings."""

    records: list[dict]
    capped: list[dict]
    settings: Settings


def _cells(settings: Settings) -> Iterator[tuple[int, str]]:
    for model in settings.models:
        for k in settings.ks:
            if supports_closure(k, model):
                yield k, model


def _capped(variant: Variant, model: str, k: int, reason: str) -> dict:
    """The record of a variant no longer run from size k on, and why."""
    return {
        "label": variant.label,
        "objective": variant.objective,
        "model": model,
        "from_k": k,
        "reason": reason,
    }


def run(settings: Settings, progress: bool = True) -> Result:
    """Measure every variant on every (k, model) cell, smallest k first, with a progress bar."""
    from tqdm import tqdm

    all_variants = variants(settings.methods)
    cells = list(_cells(settings))
    records, capped, stopped = [], [], {}
    bar = tqdm(
        total=len(cells) * len(all_variants),
        desc="bench solvers",
        unit="cell",
        disable=None if progress else True,
    )
    for k, model in cells:
        instances = Instances.draw(k, model, settings)
        for variant in all_variants:
            bar.set_postfix_str(f"{variant.label} {variant.objective} {model} k={k}", refresh=False)
            bar.update()
            key = (variant, model)
            if key in stopped:
                continue
            if _too_large(variant, instances, settings):
                stopped[key] = (
                    f"l × l projection over {settings.dense_bytes / 1e6:.0f} MB at k = {k}"
                )
                capped.append(_capped(variant, model, k, stopped[key]))
                continue
            try:
                cold, warm = measure(variant, instances, settings)
            except Exception as exc:  # noqa: BLE001 (a backend that raises is reported, not run again at larger k)
                stopped[key] = f"raised {type(exc).__name__}: {exc}"
                capped.append(_capped(variant, model, k, stopped[key]))
                continue
            records.append(record(variant, instances, cold, False))
            if warm is not None and warm.time:
                records.append(record(variant, instances, warm, True))
            median = records[-1 if warm is None else -2]["median_time_s"]
            if median > settings.cap_s:
                stopped[key] = (
                    f"median {median * 1e3:.0f} ms > {settings.cap_s * 1e3:.0f} ms at k = {k}"
                )
                capped.append(
                    {
                        "label": variant.label,
                        "objective": variant.objective,
                        "model": model,
                        "from_k": next((kk for kk in settings.ks if kk > k), None),
                        "reason": stopped[key],
                    }
                )
    bar.close()
    return Result(records, [c for c in capped if c["from_k"] is not None], settings)


def gap_tolerance(record: dict) -> float:
    """Largest relative objective gap accepted: 1e-4, or 1e-2 for the first-order SCS (it stops at
    its own residual criteria, not at a duality gap)."""
    return 1e-2 if "scs" in record["backend"] else 1e-4


def failures(record: dict) -> list[str]:
    """What a record violates (empty: it passes; for the smoke test and the docs).

    - every solve succeeded (success_rate == 1; NaN is a failure), unless the variant is in
      :data:`KNOWN_FLAKY`;
    - relative residual and cone violation of the successful solves ≤ CHECK_TOL;
    - the reference solved every instance the variant solved (a failing reference is a failure);
    - an exact-cone method's largest |gap| ≤ :func:`gap_tolerance`; a pyramid method's gaps
      ≥ −1e-6 (an inner pyramid cannot beat the exact cone: its gap is the cost of the
      approximation, not a solver error).
    """
    out = []
    rate = record["success_rate"]
    if rate != 1 and not (math.isfinite(rate) and flaky_reason(record)):
        out.append(f"success {rate:.0%}" if math.isfinite(rate) else "no solve")
    if not rate > 0:
        return out
    if not (record["residual_rel"] <= CHECK_TOL and record["cone_violation"] <= CHECK_TOL):
        out.append("residual or cone violation > CHECK_TOL")
    if record["reference"] is None or record.get("reference_failed", 0):
        out.append(f"reference {record['reference']} failed")
    elif record["exact_cone"]:
        if not record["objective_gap_max"] <= gap_tolerance(record):
            out.append(f"gap {record['objective_gap_max']:.1e} > {gap_tolerance(record):.0e}")
    elif not record["objective_gap"] >= -1e-6:
        out.append(f"pyramid gap {record['objective_gap']:.1e} < -1e-6")
    return out


def accuracy_ok(record: dict) -> bool:
    """No :func:`failures`."""
    return not failures(record)


def never_solved(records: list[dict]) -> list[str]:
    """The variants (label · objective) that solved nothing in any record: broken, not flaky, even if allowlisted."""
    rates: dict[str, list[float]] = {}
    for r in records:
        rates.setdefault(f"{r['label']} · {r['objective']}", []).append(r["success_rate"])
    return [name for name, values in rates.items() if not any(v > 0 for v in values)]
