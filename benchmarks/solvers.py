"""``cosam bench solvers``: every registered method and backend on the same random grasps, in one run.

For each method × option variant (:func:`variants`) × objective it supports × contact
model × k, the benchmark solves seeded random force-closure grasps
(:mod:`benchmarks.grasps`), each for a short sequence of nearby wrenches: cold (no
start) and, for methods that use one, warm-started from the previous wrench's
solution, as a controller would. Per cell it records the median and quartiles of
``solve_time``, the median iterations, the worst residual ‖Gx − w‖ and cone violation
of the successful solves, and the relative objective gap to a tight-tolerance
reference of the same objective (:data:`REFERENCES`).

Slow variants are capped: once a variant's median solve time exceeds
``Settings.cap_s`` at some k, larger k are skipped for it and listed as capped (as is a
variant whose backend raises, from that k on).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from benchmarks.grasps import random_grasp, supports_closure, wrench_sequence
from grasp_forces import CHECK_TOL, Grasp, MethodInfo, available_methods, solve

#: Tight-tolerance reference per objective: (method, options).
REFERENCES = {
    "min_normal": ("socp", {"tol": 1e-12, "max_iter": 500}),
    "min_norm": ("socp", {"tol": 1e-12, "max_iter": 500}),
    "bhm": ("bhm-newton", {"tol": 1e-12}),
}
#: The projections of the BHM gradient flow.
PROJECTIONS = ("direct", "block", "reduced")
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
    def quick(cls, **changes) -> "Settings":
        base = dict(ks=(3, 6), grasps=2, wrenches=3, cell_s=0.3, cap_s=0.05, min_samples=2)
        return cls(**(base | changes))


def _installed_cvxpy() -> set[str]:
    import cvxpy

    return set(cvxpy.installed_solvers())


def _backends(info: MethodInfo) -> list[tuple[str, dict]]:
    """(backend name, options) of every installed backend of a method; [("", {})] for one-backend methods."""
    options = set(info.options)
    if info.name == "socp" and "backend" in options:
        cvx = [s for s in CVXPY_SOCP_SOLVERS if s in _installed_cvxpy()]
        return [("clarabel", {})] + [(f"cvxpy-{s.lower()}", {"backend": "cvxpy", "cvxpy_solver": s}) for s in cvx]
    if info.name == "qp" and "solver" in options:
        import qpsolvers

        return [(s, {"solver": s}) for s in sorted(qpsolvers.available_solvers)]
    if info.name == "sdp" and "solver" in options:
        return [(s.lower(), {"solver": s}) for s in CVXPY_SDP_SOLVERS if s in _installed_cvxpy()]
    if "projection" in options:
        return [(p, {"projection": p}) for p in PROJECTIONS]
    return [("", {})]


def _exact_cone(info: MethodInfo) -> bool:
    """Whether the method works with the exact cones (not a friction pyramid)."""
    return "facets" not in info.options


def variants(methods: tuple[str, ...] | None = None) -> list[Variant]:
    """Every registered method (or those named) × installed backend × supported objective."""
    registered = available_methods()
    unknown = set(methods or ()) - set(registered)
    if unknown:
        raise ValueError(f"--methods: unknown method(s) {sorted(unknown)}; registered: {sorted(registered)}")
    out = []
    for name, info in registered.items():
        if methods and name not in methods:
            continue
        for backend, options in _backends(info):
            for objective in info.objectives:
                out.append(Variant(name, objective, backend, tuple(sorted(options.items())), info.warm_start,
                                   _exact_cone(info)))
    return out


def _reference_value(grasp: Grasp, wrench: np.ndarray, method: str, objective: str, options: dict) -> float:
    """The reference objective value, NaN when the reference solve fails or raises."""
    try:
        sol = solve(grasp, wrench, method, objective, **options)
    except Exception:  # a broken reference leaves the gaps unknown, not the run aborted
        return math.nan
    return sol.objective if sol.success else math.nan


@dataclass
class Instances:
    """The grasps and wrench sequences of one (k, model) cell, shared by every variant."""

    k: int
    model: str
    grasps: list[Grasp]
    wrenches: list[np.ndarray]
    references: dict[str, np.ndarray] = field(default_factory=dict)

    @classmethod
    def draw(cls, k: int, model: str, settings: Settings) -> "Instances":
        rng = np.random.default_rng([settings.seed, k, settings.models.index(model)])
        grasps = [random_grasp(rng, k, model) for _ in range(settings.grasps)]
        return cls(k, model, grasps, [wrench_sequence(rng, settings.wrenches) for _ in grasps])

    def reference(self, objective: str) -> np.ndarray:
        """grasps × wrenches reference objective values (NaN where no reference exists or it failed)."""
        if objective not in self.references:
            values = np.full((len(self.grasps), len(self.wrenches[0])), math.nan)
            method, options = REFERENCES.get(objective, (None, {}))
            if method in available_methods():
                for g, (grasp, ws) in enumerate(zip(self.grasps, self.wrenches)):
                    for j, w in enumerate(ws):
                        values[g, j] = _reference_value(grasp, w, method, objective, options)
            self.references[objective] = values
        return self.references[objective]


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

    def add(self, sol, reference: float, wrench: np.ndarray) -> None:
        """One solve; ``residual_rel`` and the cone violation relative to 1 + ‖w‖, the library's scale."""
        self.time.append(sol.solve_time)
        self.success.append(bool(sol.success))
        if sol.success:
            self.iterations.append(sol.iterations)
            scale = 1.0 + float(np.linalg.norm(wrench))
            self.residual.append(sol.residual)
            self.residual_rel.append(sol.residual / scale)
            self.cone_violation.append(max(0.0, -sol.cone_margin) / scale)
            self.gap.append((sol.objective - reference) / abs(reference) if reference else math.nan)


def _too_large(variant: Variant, instances: Instances, settings: Settings) -> bool:
    """A dense BHM projection of an l × l matrix beyond ``settings.dense_bytes`` (l = n², n = Σ block sizes)."""
    if dict(variant.options).get("projection") not in DENSE_PROJECTIONS:
        return False
    n = sum({"fp": 1, "pcwf": 3, "sf": 4}[c.model] for c in instances.grasps[0].contacts)
    return 8.0 * n**4 > settings.dense_bytes


def measure(variant: Variant, instances: Instances, settings: Settings) -> tuple[Samples, Samples | None]:
    """(cold, warm) samples of one cell; warm is None for methods that take no start.

    Each grasp's first wrench is solved untimed (it fills the per-grasp and per-structure
    caches and starts the warm chain); then the wrenches are visited in order, grasp by
    grasp within each, cold and warm-started from that grasp's previous solution. Sampling
    stops once ``cell_s`` of solve time is spent and ``min_samples`` cold solves are taken.
    """
    reference = instances.reference(variant.objective)
    cold, warm = Samples(), (Samples() if variant.warm_start else None)
    kwargs = variant.kwargs
    previous: dict[int, object] = {}
    spent = 0.0
    with warnings.catch_warnings():  # cvxpy's "may be inaccurate": the status and the record say so
        warnings.simplefilter("ignore", UserWarning)
        for j in range(1, len(instances.wrenches[0])):
            for g, (grasp, ws) in enumerate(zip(instances.grasps, instances.wrenches)):
                if g not in previous:
                    previous[g] = solve(grasp, ws[0], variant.method, variant.objective, **kwargs)
                    spent += previous[g].solve_time
                sol = solve(grasp, ws[j], variant.method, variant.objective, **kwargs)
                cold.add(sol, reference[g, j], ws[j])
                spent += sol.solve_time
                if warm is not None:
                    sol = solve(grasp, ws[j], variant.method, variant.objective, warm_start=previous[g], **kwargs)
                    warm.add(sol, reference[g, j], ws[j])
                    previous[g] = sol
                    spent += sol.solve_time
                if spent > settings.cell_s and len(cold.time) >= settings.min_samples:
                    return cold, warm
    return cold, warm


def _max(values: list[float]) -> float:
    return float(max(values)) if values else math.nan


def record(variant: Variant, instances: Instances, samples: Samples, warm: bool) -> dict:
    """The JSON record of one cell (times in s; gap relative, signed: > 0 is worse than the reference)."""
    q1, median, q3 = np.percentile(samples.time, [25, 50, 75]) if samples.time else (math.nan,) * 3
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


def run(settings: Settings, progress: bool = True) -> Result:
    """Measure every variant on every (k, model) cell, smallest k first, with a progress bar."""
    from tqdm import tqdm

    all_variants = variants(settings.methods)
    cells = list(_cells(settings))
    records, capped, stopped = [], [], {}
    bar = tqdm(total=len(cells) * len(all_variants), desc="bench solvers", unit="cell", disable=not progress)
    for k, model in cells:
        instances = Instances.draw(k, model, settings)
        for variant in all_variants:
            bar.set_postfix_str(f"{variant.label} {variant.objective} {model} k={k}", refresh=False)
            bar.update()
            key = (variant, model)
            if key in stopped:
                continue
            if _too_large(variant, instances, settings):
                stopped[key] = f"l × l projection over {settings.dense_bytes / 1e6:.0f} MB at k = {k}"
                capped.append({"label": variant.label, "objective": variant.objective, "model": model, "from_k": k,
                               "reason": stopped[key]})
                continue
            try:
                cold, warm = measure(variant, instances, settings)
            except Exception as exc:  # a backend that raises is reported, and not run again at larger k
                stopped[key] = f"raised {type(exc).__name__}: {exc}"
                capped.append({"label": variant.label, "objective": variant.objective, "model": model, "from_k": k,
                               "reason": stopped[key]})
                continue
            records.append(record(variant, instances, cold, False))
            if warm is not None and warm.time:
                records.append(record(variant, instances, warm, True))
            median = records[-1 if warm is None else -2]["median_time_s"]
            if median > settings.cap_s:
                stopped[key] = f"median {median * 1e3:.0f} ms > {settings.cap_s * 1e3:.0f} ms at k = {k}"
                capped.append({"label": variant.label, "objective": variant.objective, "model": model,
                               "from_k": next((kk for kk in settings.ks if kk > k), None), "reason": stopped[key]})
    bar.close()
    return Result(records, [c for c in capped if c["from_k"] is not None], settings)


def gap_tolerance(record: dict) -> float:
    """Largest relative objective gap accepted: 1e-4, or 1e-2 for the first-order SCS (it stops at
    its own residual criteria, not at a duality gap)."""
    return 1e-2 if "scs" in record["backend"] else 1e-4


def accuracy_ok(record: dict) -> bool:
    """The accuracy fields of a record within the library's tolerances (for the smoke test and the docs).

    Relative residual and cone violation ≤ CHECK_TOL; an exact-cone method's largest
    |gap| ≤ :func:`gap_tolerance`; a pyramid method's gaps ≥ −1e-6 (an inner pyramid cannot beat the
    exact cone: its gap is the cost of the approximation, not a solver error). A record
    without a successful solve has no accuracy to check.
    """
    if not record["success_rate"] > 0:
        return True
    if not (record["residual_rel"] <= CHECK_TOL and record["cone_violation"] <= CHECK_TOL):
        return False
    if record["reference"] is None:
        return True
    if not math.isfinite(record["objective_gap_max"]):  # the reference itself failed
        return True
    if record["exact_cone"]:
        return record["objective_gap_max"] <= gap_tolerance(record)
    return record["objective_gap"] >= -1e-6
