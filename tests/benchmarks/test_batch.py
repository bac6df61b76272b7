"""``benchmarks.batch``: its records check the batch against the per-grasp loop, per model."""

import pytest

from benchmarks import batch


@pytest.mark.parametrize("model", ["pcwf", "sf"])
def test_records_agree_with_the_per_grasp_loop(model):
    (record,) = batch.run((3,), 40, (model,), progress=False)
    assert record["model"] == model and record["grasps"] == 40
    assert record["verdicts_differ"] == record["verdict_only_differ"] == 0
    assert record["bhm_status_differ"] == 0
    assert record["min_normal_status_differ"] == 0
    assert record["bhm_x_rel_max"] < 1e-6 and record["min_normal_value_rel_max"] < 1e-6
    assert record["margin_abs_max"] < 1e-6  # margins ≤ μ/k, to 1e-6 relative
    for key in ("closure", "verdict", "bhm", "min_normal"):
        assert record[f"batch_{key}_per_s"] > 0 and record[f"loop_{key}_per_s"] > 0
    assert f"| 3 | {model.upper()} | 40 |" in batch.table([record])
