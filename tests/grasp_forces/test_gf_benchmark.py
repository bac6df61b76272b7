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


def test_hot_path_records():
    records = socp_paths.hot_path(ks=[2], repeats=3)
    assert records[0]["k"] == 2
    assert all(records[0][key] > 0 for key in ("cached_us", "cached_min_norm_us", "fresh_us"))
