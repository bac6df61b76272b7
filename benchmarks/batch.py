"""``cosam bench batch``: :func:`grasp_forces.batch.evaluate` against the per-grasp loop, in one run.

Per k and contact model (point contacts with friction or soft fingers, μ = 0.5, μ_t =
5 mm, on a ball of radius 50 mm) the grasps are drawn at random — uniform contact
directions, so about half are not force closure — plus a tenth with collinear contacts,
and the wrench is the weight of 1 kg plus a random load. Timed, each over all N grasps
(the median of REPEATS calls): the batch call for the verdict and margin (with σ_min),
for the verdict alone (``margin=False``, with σ_min), for the BHM forces alone and for
the min-Σf_n forces alone; and the per-grasp loop of ``Grasp.force_closure()`` +
``internal_force_margin()`` + ``sigma_min()``, ``solve(..., "bhm-newton")`` and
``solve(..., "socp", "min_normal")``. The same loop checks the batch answers: identical
verdicts (of both batch calls), the statuses that differ, BHM x against
``solve(..., "bhm-newton", tol=1e-12)`` (the default test stops within about 1e-6 of the
optimum, the batch within 1e-12; where the two differ by more than 1e-6, against
``solve(..., "sdp")`` instead, counted as ``bhm_newton_overruled``) and min-Σf_n optimal
values (the forces of a linear objective need not be unique), as relative errors.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from benchmarks.report import markdown_table, write_csv, write_json
from grasp_forces import Grasp, solve
from grasp_forces.batch import evaluate

#: The load: the weight of 1 kg plus a random force (N) and moment (N·m) of these scales.
WRENCH_SCALE = np.array([2.0, 2.0, 2.0, 0.05, 0.05, 0.05])
#: Friction coefficient, and the soft fingers' torsional μ_t (m).
MU, TORSIONAL_MU = 0.5, 0.005
#: Timed calls of each batch evaluation; the median counts (the machine is shared).
REPEATS = 5


def grasps(rng: np.random.Generator, n: int, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(positions, normals) of n random k-contact grasps on the ball, a tenth collinear."""
    d = rng.normal(size=(n, k, 3))
    d /= np.linalg.norm(d, axis=2, keepdims=True)
    positions, normals = 0.05 * d, -d
    collinear = rng.random(n) < 0.1
    positions[collinear, :, 1:] = 0.0
    positions[collinear, :, 0] = rng.uniform(-0.05, 0.05, size=(int(collinear.sum()), k))
    return positions, normals


def _computed(array: np.ndarray | None) -> np.ndarray:
    """A result array that was asked for (not None)."""
    if array is None:
        raise RuntimeError("batch.evaluate did not compute a requested output")
    return array


def _rate(n: int, seconds: float) -> float:
    return n / seconds if seconds > 0 else math.inf


def measure(k: int, n: int, model: str = "pcwf", seed: int = 0) -> dict:
    """One record: grasps per second of each batch call and of the per-grasp loop, and the checks."""
    rng = np.random.default_rng([seed, k])
    positions, normals = grasps(rng, n, k)
    wrench = np.array([0.0, 0.0, 9.81, 0.0, 0.0, 0.0]) + WRENCH_SCALE * rng.normal(size=6)
    torsional = TORSIONAL_MU if model == "sf" else None
    contacts: dict[str, Any] = {"mu": MU, "model": model, "torsional_mu": torsional}

    def grasp(i: int) -> Grasp:
        return Grasp.from_arrays(positions[i], normals[i], **contacts)

    # Compiled (or loaded from the cache), and the per-grasp backends imported, before timing.
    evaluate(positions[:2], normals[:2], wrench=wrench, **contacts)
    solve(grasp(0), wrench, "socp", "min_normal")
    timed, results = {}, {}
    calls: tuple[tuple[str, dict[str, Any]], ...] = (
        ("closure", {}),
        ("verdict", {"margin": False}),
        ("bhm", {"wrench": wrench, "min_normal": False}),
        ("min_normal", {"wrench": wrench, "bhm": False}),
    )
    for key, kwargs in calls:
        durations = []
        for _ in range(REPEATS):
            start = time.perf_counter()
            results[key] = evaluate(positions, normals, **contacts, **kwargs)
            durations.append(time.perf_counter() - start)
        timed[key] = float(np.median(durations))
    closure = results["closure"].closure
    verdicts = results["verdict"].closure
    margins = results["closure"].margin
    bhm_status, bhm_x = _computed(results["bhm"].bhm_status), _computed(results["bhm"].bhm_x)
    mn_status = _computed(results["min_normal"].min_normal_status)
    mn_value = _computed(results["min_normal"].min_normal_objective)
    loop = {"closure": 0.0, "bhm": 0.0, "min_normal": 0.0}
    checks = {
        "verdicts_differ": 0,
        "verdict_only_differ": 0,
        "bhm_status_differ": 0,
        "min_normal_status_differ": 0,
        "bhm_x_rel_max": 0.0,
        "bhm_newton_overruled": 0,
        "min_normal_value_rel_max": 0.0,
        "margin_abs_max": 0.0,
    }
    for i in range(n):
        start = time.perf_counter()
        one = grasp(i)
        verdict = one.force_closure()
        margin = one.internal_force_margin() if one.rank == 6 else math.nan
        one.sigma_min()
        loop["closure"] += time.perf_counter() - start
        start = time.perf_counter()
        solve(grasp(i), wrench, "bhm-newton")
        loop["bhm"] += time.perf_counter() - start
        # The check against a tight solve: solve()'s default test stops within ~1e-6 of the optimum.
        reference = solve(grasp(i), wrench, "bhm-newton", tol=1e-12)
        start = time.perf_counter()
        socp = solve(grasp(i), wrench, "socp", "min_normal")
        loop["min_normal"] += time.perf_counter() - start
        checks["verdicts_differ"] += int(verdict != closure[i])
        checks["verdict_only_differ"] += int(verdict != verdicts[i])
        if math.isfinite(margin):
            checks["margin_abs_max"] = max(checks["margin_abs_max"], abs(margin - margins[i]))
        checks["bhm_status_differ"] += int(reference.status != bhm_status[i])
        if reference.success and bhm_status[i] == "optimal":
            error = np.linalg.norm(bhm_x[i] - reference.x) / np.linalg.norm(reference.x)
            if error > 1e-6:
                # The SDP formulation of the same Φ arbitrates (Φ is strictly convex).
                checks["bhm_newton_overruled"] += 1
                sdp = solve(grasp(i), wrench, "sdp")
                error = np.linalg.norm(bhm_x[i] - sdp.x) / np.linalg.norm(sdp.x)
            checks["bhm_x_rel_max"] = max(checks["bhm_x_rel_max"], float(error))
        checks["min_normal_status_differ"] += int(socp.status != mn_status[i])
        if socp.success and mn_status[i] == "optimal":
            error = abs(mn_value[i] - socp.fun) / abs(socp.fun)
            checks["min_normal_value_rel_max"] = max(
                checks["min_normal_value_rel_max"], float(error)
            )
    record = {"k": k, "model": model, "grasps": n, "force_closure_share": float(closure.mean())}
    for key, seconds in timed.items():
        record[f"batch_{key}_per_s"] = _rate(n, seconds)
        # The verdict-only call against the loop's verdict + margin (which it replaces).
        record[f"loop_{key}_per_s"] = _rate(n, loop.get(key, loop["closure"]))
        record[f"{key}_speedup"] = loop.get(key, loop["closure"]) / seconds
    return record | checks


def run(ks=(3, 4), n: int = 10000, models=("pcwf",), progress: bool = True) -> list[dict]:
    from tqdm import tqdm

    cases = [(k, model) for model in models for k in ks]
    bar = tqdm(cases, desc="bench batch", disable=None if progress else True)
    return [measure(k, n, model) for k, model in bar]


def table(records: list[dict]) -> str:
    header = [
        "k",
        "model",
        "grasps",
        "force closure",
        "verdict + margin /s (loop)",
        "verdict only /s",
        "BHM forces /s (loop)",
        "min Σf_n /s (loop)",
        "verdicts (+ verdict only), statuses differ",
        "BHM x rel. err.",
        "min Σf_n rel. err.",
    ]
    rows = []
    for r in records:
        rates = [
            f"{r[f'batch_{key}_per_s']:.3g} ({r[f'loop_{key}_per_s']:.3g}, ×{r[f'{key}_speedup']:.0f})"
            for key in ("closure", "bhm", "min_normal")
        ]
        rates.insert(1, f"{r['batch_verdict_per_s']:.3g}")
        differ = (
            f"{r['verdicts_differ']} + {r['verdict_only_differ']}, "
            f"{r['bhm_status_differ']} / {r['min_normal_status_differ']}"
        )
        rows.append(
            [
                r["k"],
                r["model"].upper(),
                r["grasps"],
                f"{r['force_closure_share']:.0%}",
                *rates,
                differ,
                f"{r['bhm_x_rel_max']:.1e} ({r['bhm_newton_overruled']} by SDP)",
                f"{r['min_normal_value_rel_max']:.1e}",
            ]
        )
    return markdown_table(header, rows)


def write(records: list[dict], machine: dict, machine_text: str, out, json_path=None) -> list:
    """batch.md, batch.csv and batch.json (or ``json_path``) under ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "batch.md").write_text(f"Machine: {machine_text}\n\n{table(records)}\n")
    write_csv(out / "batch.csv", records)
    json_path = json_path or out / "batch.json"
    write_json(json_path, {"machine": machine, "records": records})
    return [out / "batch.md", out / "batch.csv", json_path]
