"""The peers of ``cosam bench solvers --peers`` reach cosam's optimum on the same grasps; Drake's
re-solve where pydrake (with its Clarabel) is installed, and a note where it is not."""

import math

import numpy as np
import pytest

from benchmarks import peers
from benchmarks.grasps import random_grasp, wrench_sequence
from grasp_forces import solve


def _value(peer, wrench):
    return peers._call(peer, wrench)[1]


@pytest.mark.parametrize("model", ["pcwf", "sf"])
def test_raw_clarabel_and_daqp_reach_cosams_optimum(model):
    """On cosam's own data (working units included: these wrenches exceed the 11 N band)."""
    rng = np.random.default_rng(4)
    grasp = random_grasp(rng, 4, model)
    fresh, updated = peers.RawClarabel(grasp), peers.RawClarabel(grasp, update=True)
    daqp = peers.DaqpDirect(grasp)
    for wrench in wrench_sequence(rng, 4) * 3.0:
        socp = solve(grasp, wrench, "socp", "min_normal").fun
        assert _value(fresh, wrench) == pytest.approx(socp, rel=1e-8)
        assert _value(updated, wrench) == pytest.approx(socp, rel=1e-8)
        qp = solve(grasp, wrench, "qp", solver="daqp").fun
        assert _value(daqp, wrench) == pytest.approx(qp, rel=1e-8)


@pytest.mark.skipif(not peers.drake_available(), reason="pydrake (with Clarabel) not installed")
@pytest.mark.parametrize("model", ["pcwf", "sf"])
def test_drake_resolve_reaches_the_socp_optimum(model):
    rng = np.random.default_rng(9)
    grasp = random_grasp(rng, 5, model)
    drake = peers.DrakeResolve(grasp)
    for wrench in wrench_sequence(rng, 3):  # the program built once, its bounds reset per wrench
        reference = solve(grasp, wrench, "socp", "min_normal", tol=1e-10).fun
        assert drake(wrench) == pytest.approx(reference, rel=1e-7)


def test_without_drake_the_column_is_skipped_with_a_note(monkeypatch):
    monkeypatch.setattr(peers, "drake_available", lambda: False)
    records, note = peers.run(peers.Settings.quick(), progress=False)
    (record,) = records
    assert "Drake (pydrake) is not installed" in note
    assert math.isnan(record["drake_s"]) and math.isnan(record["tick/drake"])
    assert record["clarabel_gap"] < 1e-6 and record["socp_object_gap"] < 1e-6
    assert "| Drake re-solve | – |" in peers.table(records)
