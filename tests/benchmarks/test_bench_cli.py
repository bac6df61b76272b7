"""Smoke runs of every ``cosam bench`` command in its quickest mode: outputs exist, parse, and are accurate.

No timing is asserted: timings on a shared machine are the benchmark's output, not a test.
"""

import csv
import json
import math

import pytest

from benchmarks.solvers import REFERENCES, failures, never_solved
from benchmarks.solvers_report import _mark
from cosam.cli import main
from grasp_forces import available_methods


def _bench(capsys, *argv) -> str:
    code = main(["bench", *map(str, argv), "--quick", "--no-progress"])
    out, err = capsys.readouterr()
    assert code == 0, err
    return out


def _outputs(out, name):
    document = json.loads((out / f"{name}.json").read_text())
    with (out / f"{name}.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert (out / f"{name}.md").read_text().count("|") > 10
    assert len(rows) == len(document["records"]) > 0
    assert document["machine"]["cpu_count"] >= 1 and document["machine"]["packages"]["numpy"]
    return document["records"]


def test_bench_solvers(capsys, tmp_path):
    json_path = tmp_path / "records.json"
    out = _bench(capsys, "solvers", "--k", "3,4", "--out", tmp_path, "--json", json_path)
    assert "socp/clarabel" in out
    (tmp_path / "solvers.json").write_text(json_path.read_text())
    records = _outputs(tmp_path, "solvers")
    for record in records:
        assert {
            "method",
            "k",
            "model",
            "median_time_s",
            "residual",
            "cone_violation",
            "warm",
        } <= set(record)
        assert not failures(record), (failures(record), record)
    assert not never_solved(records)  # an allowlisted backend must still solve something
    assert {r["method"] for r in records} == set(available_methods())  # every registered method ran
    assert any(r["warm"] for r in records) and {r["model"] for r in records} == {"pcwf", "sf"}
    assert (tmp_path / "solvers_time_sf.png").stat().st_size > 1000


def _record(**changes) -> dict:
    base = {
        "label": "socp/clarabel",
        "backend": "clarabel",
        "objective": "min_normal",
        "exact_cone": True,
        "success_rate": 1.0,
        "residual_rel": 1e-14,
        "cone_violation": 0.0,
        "reference": "socp",
        "reference_failed": 0,
        "objective_gap": 1e-10,
        "objective_gap_max": 1e-10,
        "k": 3,
        "model": "sf",
    }
    return base | changes


@pytest.mark.parametrize(
    "changes, problem",
    [
        ({"success_rate": 0.0}, "success 0%"),  # a backend failing every solve
        ({"success_rate": 0.5}, "success 50%"),
        ({"success_rate": math.nan}, "no solve"),
        (
            {"reference_failed": 2, "objective_gap_max": math.nan},
            "reference socp failed",
        ),  # a failing reference
        ({"objective_gap_max": 1e-3}, "gap"),
        (
            {"label": "qp/osqp", "success_rate": math.nan, "objective": "min_norm"},
            "no solve",
        ),  # NaN even if flaky
    ],
)
def test_failures_catch_broken_backends(changes, problem):
    record = _record(**changes)
    assert any(problem in f for f in failures(record)), failures(record)
    assert "**FAIL" in _mark(record)


def test_failures_allowlist():
    flaky = _record(label="socp/cvxpy-ecos", objective="min_norm", success_rate=0.25)
    assert not failures(flaky) and "allowlisted" in _mark(flaky)
    assert never_solved([flaky | {"success_rate": 0.0}, flaky | {"k": 4, "success_rate": 0.0}]) == [
        "socp/cvxpy-ecos · min_norm"
    ]
    assert not failures(_record(label="sdp/scs", objective="bhm", success_rate=0.5))
    assert (
        REFERENCES["bhm"][0] not in ("bhm", "bhm-newton") and "tol" in REFERENCES["bhm"][1]
    )  # independent


def test_bench_projection(capsys, tmp_path):
    _bench(capsys, "projection", "--out", tmp_path)
    records = _outputs(tmp_path, "projection")
    assert records[0]["k"] == 2 and records[0]["l"] == 64  # the paper's case: Q ∈ R^{64×64}
    for record in records:
        assert (
            record["block_vs_direct_max_abs"] < 1e-10
            and record["reduced_vs_direct_max_abs"] < 1e-10
        )
    assert (tmp_path / "projection_time.png").stat().st_size > 1000


def test_bench_batch(capsys, tmp_path):
    _bench(capsys, "batch", "--out", tmp_path)
    (record,) = _outputs(tmp_path, "batch")
    assert (
        record["verdicts_differ"]
        == record["bhm_status_differ"]
        == record["min_normal_status_differ"]
        == 0
    )
    assert record["bhm_x_rel_max"] < 1e-6 and record["min_normal_value_rel_max"] < 1e-6
    assert 0 < record["force_closure_share"] < 1


def test_bench_peers(capsys, tmp_path):
    out = _bench(capsys, "solvers", "--peers", "--out", tmp_path)
    (record,) = _outputs(tmp_path, "peers")
    assert (
        record["clarabel_gap"] < 1e-6 and record["cvxpy_gap"] < 1e-6 and record["daqp_gap"] < 1e-6
    )
    assert record["sdp_gap"] < 1e-8 and record["tick_gap"] < 1e-6
    assert "tick ÷ DAQP direct" in out and ("Drake" in out)


def test_bench_help_is_plain_text(capsys):
    """``cosam bench --help`` describes every subcommand without reStructuredText markup."""
    with pytest.raises(SystemExit):
        main(["bench", "--help"])
    text = capsys.readouterr().out
    assert "``" not in text
    words = " ".join(text.split())
    for described in (
        "solvers every grasp-force method",
        "projection BHM projection",
        "batch batch evaluation",
        "loop per-tick controller cost",
        "all every benchmark",
    ):
        assert described in words, described
    with pytest.raises(SystemExit):
        main(["bench", "batch", "--help"])
    text = capsys.readouterr().out
    assert "``" not in text and "bench-results" in text


@pytest.mark.parametrize(
    "argv",
    [
        ["solvers", "--k", "1,x"],
        ["solvers", "--methods", "nope"],
        ["projection", "--k-max", "1"],
        ["loop", "--methods", "nope"],
        ["batch", "--k", "2"],
        ["batch", "--grasps", "0"],
    ],
)
def test_bench_bad_options(capsys, tmp_path, argv):
    assert main(["bench", *argv, "--out", str(tmp_path), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("cosam bench: error:") and err.count("\n") == 1
