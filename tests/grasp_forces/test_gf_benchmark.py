"""benchmarks.socp_paths stays importable and returns one record per k (no timing asserted)."""

import pytest

from benchmarks import socp_paths


def test_socp_paths_records():
    records = socp_paths.run(ks=[2, 3], repeats=2)
    assert [r["k"] for r in records] == [2, 3]
    for r in records:
        assert r["direct_ms"] > 0 and r["cvxpy_ms"] > 0
        assert r["ratio"] == pytest.approx(r["cvxpy_ms"] / r["direct_ms"])
        assert r["objective_gap"] < 1e-6
    assert "| 2 |" in socp_paths.table(records)
