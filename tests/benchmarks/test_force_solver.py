"""ForceSolver against solve(..., "bhm-newton") and the contact frames it carries between ticks."""

import numpy as np
import pytest

from grasp_forces import Grasp, solve
from grasp_forces.contact import TANGENT_SWITCH
from grasp_forces.force_solver import ForceSolver


def _random(rng, k):
    d = rng.normal(size=(k, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return 0.05 * d, -d


@pytest.mark.parametrize(
    ("k", "model", "f_max"), [(3, "pcwf", None), (4, "pcwf", 80.0), (2, "sf", None)]
)
def test_ticks_match_solve(k, model, f_max):
    """Cold and warm ticks on random grasps: the x of solve() on the same contacts and frames."""
    rng = np.random.default_rng(k)
    mu_t = 0.005 if model == "sf" else None
    solver = ForceSolver(k, model, mu=0.7, torsional_mu=mu_t, f_max=f_max, tol=1e-12)
    compared = 0
    for _ in range(15):
        positions, normals = _random(rng, k)
        wrench = np.array([0.0, 0.0, 9.81, 0.0, 0.0, 0.0]) + rng.normal(size=6) * [
            2,
            2,
            2,
            0.05,
            0.05,
            0.05,
        ]
        solver.reset()
        for _ in range(4):
            solver.update(positions, normals, wrench)
            result = solver.solve()
            grasp = Grasp.from_arrays(
                positions, normals, 0.7, model, mu_t, tangents=solver.frames[:, :, 0], f_max=f_max
            )
            reference = solve(grasp, wrench, "bhm-newton", tol=1e-12)
            assert result.status == reference.status
            if not reference.success:
                break
            compared += 1
            np.testing.assert_allclose(
                result.x, reference.x, rtol=0, atol=1e-10 * np.abs(reference.x).max()
            )
            as_solution = result.to_solution()
            assert as_solution.success and as_solution.residual == pytest.approx(
                result.residual, abs=1e-12
            )
            assert as_solution.cone_margin == pytest.approx(result.cone_margin, rel=1e-9, abs=1e-12)
            positions = positions + rng.normal(size=(k, 3)) * 2e-4
            wrench = wrench + rng.normal(size=6) * [0.05, 0.05, 0.05, 0.001, 0.001, 0.001]
    assert compared > 10


def test_given_grasp_map():
    rng = np.random.default_rng(7)
    positions, normals = _random(rng, 4)
    grasp = Grasp.from_arrays(positions, normals, 0.8)
    wrench = np.array([0.1, 0.0, 5.0, 0.0, 0.01, 0.0])
    solver = ForceSolver(4, mu=0.8, tol=1e-12)
    solver.update(grasp_map=grasp.grasp_map(), wrench=wrench)
    reference = solve(grasp, wrench, "bhm-newton", tol=1e-12)
    np.testing.assert_allclose(
        solver.solve().x, reference.x, rtol=0, atol=1e-10 * np.abs(reference.x).max()
    )


def test_rolling_across_the_tangent_switch_stays_warm():
    """A contact whose normal crosses |n_x| = TANGENT_SWITCH (where the default tangent jumps):
    every tick warm-starts in ≤ 3 Newton iterations, and the carried frame moves continuously."""
    solver = ForceSolver(3, mu=0.8)
    angles = np.linspace(np.arccos(TANGENT_SWITCH) + 0.05, np.arccos(TANGENT_SWITCH) - 0.05, 25)
    wrench = np.array([0.0, 0.0, 4.0, 0.0, 0.0, 0.0])
    previous = None
    crossed = False
    for tick, angle in enumerate(angles):
        # Three contacts 120° apart roll about z; contact 0's inward normal sweeps through |n_x| = 0.9.
        phases = angle + np.array([0.0, 2.0, 4.0]) * np.pi / 3
        directions = np.column_stack((np.cos(phases), np.sin(phases), np.full(3, 0.1)))
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        solver.update(0.05 * directions, -directions, wrench)
        result = solver.solve()
        assert result.success
        crossed |= abs(solver.normals[0, 0]) > TANGENT_SWITCH
        if tick:
            assert result.warm and result.nit <= 3
            assert np.linalg.norm(solver.frames[0, :, 0] - previous) < 0.05
        previous = solver.frames[0, :, 0].copy()
    assert crossed


def test_bad_input_names_the_field():
    solver = ForceSolver(3)
    with pytest.raises(ValueError, match="update"):
        solver.solve()
    with pytest.raises(ValueError, match="positions"):
        solver.update(np.zeros((2, 3)), np.ones((3, 3)), np.zeros(6))
    solver.update(np.zeros((3, 3)), np.ones((3, 3)), [0, 0, np.nan, 0, 0, 0])
    with pytest.raises(ValueError, match="wrench"):
        solver.solve()
    solver.update(np.eye(3), np.array([[1.0, 0, 0], [0, 0, 0], [0, 0, 1.0]]), np.zeros(6))
    with pytest.raises(ValueError, match=r"normals\[1\]"):
        solver.solve()


def _rotations(rng, normals):
    """Frames with the given unit normals as z and random tangents (right-handed)."""
    tangents = rng.normal(size=normals.shape)
    tangents -= np.einsum("ij,ij->i", tangents, normals)[:, None] * normals
    tangents /= np.linalg.norm(tangents, axis=1, keepdims=True)
    return np.stack((tangents, np.cross(normals, tangents), normals), axis=2)


def test_given_frames_match_solve_in_those_frames():
    """Positions with whole contact frames (random tangents): the x of solve() on the grasp with
    those tangents, tick after tick, the previous x warm-starting as it is."""
    rng = np.random.default_rng(11)
    solver = ForceSolver(3, "sf", mu=0.6, torsional_mu=0.004, tol=1e-12)
    positions, normals = _random(rng, 3)
    wrench = np.array([0.2, -0.1, 6.0, 0.01, 0.0, 0.02])
    frames = _rotations(rng, normals)
    for tick in range(6):
        solver.update(positions, wrench=wrench, frames=frames)
        result = solver.solve()
        grasp = Grasp.from_arrays(positions, normals, 0.6, "sf", 0.004, tangents=frames[:, :, 0])
        reference = solve(grasp, wrench, "bhm-newton", tol=1e-12)
        assert result.success and reference.success and result.warm == (tick > 0)
        np.testing.assert_allclose(
            result.x, reference.x, rtol=0, atol=1e-10 * np.abs(reference.x).max()
        )
        np.testing.assert_allclose(result.to_solution().grasp.grasp_map(), grasp.grasp_map())
        positions = positions + rng.normal(size=(3, 3)) * 1e-4
        wrench = wrench + rng.normal(size=6) * 0.01
    solver.warm_start(np.zeros(solver.m))  # not inside the cones: the tick restarts cold
    solver.update(positions, wrench=wrench, frames=frames)
    assert solver.solve().success


def test_bad_frames_name_the_field():
    rng = np.random.default_rng(3)
    positions, normals = _random(rng, 3)
    frames = _rotations(rng, normals)
    solver = ForceSolver(3)
    with pytest.raises(ValueError, match="frames"):
        solver.update(positions, normals, np.zeros(6), frames=frames)
    for i, bad in ((1, 1.01), (2, -1.0)):  # not unit length; left-handed
        skewed = frames.copy()
        skewed[i, :, 1] *= bad
        solver.update(positions, wrench=np.ones(6), frames=skewed)
        with pytest.raises(ValueError, match=rf"frames\[{i}\]: must be a rotation"):
            solver.solve()
    skewed = frames.copy()
    skewed[0, 0, 0] = np.inf
    solver.update(positions, wrench=np.ones(6), frames=skewed)
    with pytest.raises(ValueError, match="frames: contains NaN"):
        solver.solve()
