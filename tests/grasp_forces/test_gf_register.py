"""Registering a method from outside the package, warm starts, and the docs' example."""

import re
from pathlib import Path

import numpy as np
import pytest

from grasp_forces import Contact, Grasp, available_methods, registry, solve

DOC = Path(__file__).resolve().parents[2] / "docs" / "grasp_forces.md"
GRASP = Grasp([Contact([0, -0.05, 0], [0, 1, 0], mu=0.5), Contact([0, 0.05, 0], [0, -1, 0], mu=0.5)])
W = np.array([0, 0, 9.81, 0, 0, 0])


@pytest.fixture
def docs_method():
    """Run the "Adding a method" example of docs/grasp_forces.md as a user's script would."""
    text = DOC.read_text()
    section = text[text.index("## Adding a method") :]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    namespace = {}
    exec(compile(code, str(DOC), "exec"), namespace)
    yield namespace
    registry._REGISTRY.pop("lstsq-squeeze", None)


def test_method_registered_from_outside_is_listed_and_solves(docs_method):
    info = available_methods()["lstsq-squeeze"]
    assert info.models == frozenset({"pcwf"}) and info.objectives == ("squeeze",)
    assert info.options == ("squeeze",)
    # G⁺w carries the load by friction alone (f_n = 0); the squeeze adds f_n = s per finger.
    sol = solve(GRASP, W, "lstsq-squeeze", squeeze=30.0)
    assert sol.success and sol.objective == 30.0
    assert sol.normal_forces == pytest.approx([30.0, 30.0])
    assert sol.object_forces[:, 2] == pytest.approx([4.905, 4.905])
    # 2 N is below the μ f_n ≥ mg/2 the friction needs: the library rejects the claim
    weak = solve(GRASP, W, "lstsq-squeeze", squeeze=2.0)
    assert weak.status == "error" and "cone violated" in weak.message
    assert docs_method["sol"].success  # the example's own call
    with pytest.raises(ValueError, match="options"):
        solve(GRASP, W, "lstsq-squeeze", squeez=1.0)


def test_warm_start_is_used_and_harmless():
    assert available_methods()["qp"].warm_start
    cold = solve(GRASP, W, "qp")
    warm = solve(GRASP, W, "qp", warm_start=cold)
    assert warm.success and warm.objective == pytest.approx(cold.objective, rel=1e-7)
    assert warm.iterations <= cold.iterations + 50
    failed = solve(GRASP, [0, 0, 0, 0, 1, 0], "qp")
    assert solve(GRASP, W, "qp", warm_start=failed).success  # a failed tick is ignored
