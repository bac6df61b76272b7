"""Short full-loop runs of the CoSAM² pipeline against MuJoCo (a few simulated seconds)."""

import itertools
import math

import numpy as np
import pytest

from sim import experiment, metrics
from sim.config import DEFAULT_METHOD, ExperimentConfig
from sim.scenarios import make_loop
from sim.sensing import SensorNoise

pytestmark = pytest.mark.slow


def _quintic(tau):
    tau = min(max(tau, 0.0), 1.0)
    return 10 * tau**3 - 15 * tau**4 + 6 * tau**5


def _run(config):
    scenario, log = experiment.run(config)
    series = metrics.time_series(scenario, log)
    return scenario, log, series, metrics.summary(scenario, log, series)


@pytest.fixture(scope="module")
def coordinated():
    # The Section 5 task, compressed: 100 mm in 2.5 s, 3 s simulated.
    return _run(ExperimentConfig(duration=3.0, move_time=2.5))


def test_section5_pass_bars_over_a_short_horizon(coordinated):
    scenario, log, series, summary = coordinated
    assert not summary["dropped"]
    assert summary["control_rate_hz"] == pytest.approx(500.0)
    # The object follows the commanded lift: z(t) = z0 + 0.1 s(t/T), quintic s.
    z0 = scenario.hand.obj.initial_position[2]
    expected = np.array([z0 + 0.1 * _quintic(t / 2.5) for t in series["time"]])
    assert np.max(np.abs(series["object_position"][:, 2] - expected)) < 2e-3
    assert summary["object_position_error_final_m"] < 2e-3
    # Forces tracked after the transient, nothing slides, little slip.
    assert summary["force_tracking_error_rel"] < 0.10
    assert summary["max_friction_ratio"] < 0.95
    assert summary["max_slip_m"] < 2e-3
    # The measured forces hold the ball: once the release transient (the weld carried
    # part of the weight) is over, their vertical sum is the weight plus m·z̈ of the lift.
    weight = scenario.hand.obj.mass * 9.81
    total_z = np.array([sum(f.contact.force[2] for f in tick.truth.fingers) for tick in log.ticks])
    settled = series["time"] > 0.3
    assert np.all(np.abs(total_z[settled] - weight) < 0.03 * weight)


def test_coordinated_law_moves_the_contacts_toward_antipodal(coordinated):
    _, _, series, summary = coordinated
    error = series["antipodal_error_deg"]
    assert summary["antipodal_error_initial_deg"] == pytest.approx(
        14.0, abs=0.05
    )  # contacts 166° apart
    assert error[-1] < 0.5 * error[0]
    assert np.all(np.diff(error[::25]) < 0)  # monotone (sampled every 50 ms)
    # The grasp quality f = ‖p₂ − p₁‖² rises toward its antipodal optimum 4ρ².
    rho = 0.04
    assert series["quality"][0] == pytest.approx(
        4 * rho**2 * math.cos(math.radians(7.0)) ** 2, rel=1e-3
    )
    assert series["quality"][-1] > series["quality"][0]
    # Equal λ keeps u₁ − u₂ at 2° while u₁ + u₂ decays (docs/simulation.md, Section 5
    # reproduction): check on the sensed contacts.
    u = np.degrees(series["alpha_o"][:, :, 0])
    np.testing.assert_allclose(u[:, 0] - u[:, 1], 2.0, atol=0.1)


def test_individual_law_keeps_the_non_optimal_grasp():
    _, _, series, summary = _run(ExperimentConfig(law="individual", duration=2.0, move_time=2.0))
    assert not summary["dropped"]
    np.testing.assert_allclose(
        np.degrees(series["alpha_o"][-1]), [[8.0, 90.0], [6.0, -90.0]], atol=0.2
    )
    assert summary["antipodal_error_final_deg"] == pytest.approx(14.0, abs=0.3)
    assert summary["max_friction_ratio"] < 0.95


def test_larger_step_size_converges_faster(coordinated):
    _, _, slow_series, _ = coordinated
    _, _, fast_series, fast = _run(ExperimentConfig(lam=0.4, duration=1.5, move_time=2.5))
    k = len(fast_series["time"]) - 1
    assert fast_series["antipodal_error_deg"][k] < 0.5 * slow_series["antipodal_error_deg"][k]
    assert not fast["dropped"] and fast["max_slip_m"] < 2e-3
    # Stopped mid-lift: the position error is against the lift commanded at the final
    # time, the goal error against the full 100 mm.
    t_end = fast_series["time"][-1]
    assert fast["object_position_error_final_m"] < 2e-3
    assert fast["object_goal_error_final_m"] == pytest.approx(
        0.1 * (1 - _quintic(t_end / 2.5)), abs=2e-3
    )
    assert fast["object_goal_error_final_m"] > 0.03


def test_bhm_keeps_solving_at_an_antipodal_grasp():
    # λ = 10 /s makes the grasp antipodal within 0.1 s; bhm, warm-started at an optimum
    # that barely changes, used to stop on "step size underflow" there (at 0.69 s).
    _, _, _series, summary = _run(
        ExperimentConfig(method="bhm", lam=10.0, duration=1.0, move_time=2.5)
    )
    assert not summary["aborted"] and not summary["dropped"] and summary["solver_failures"] == 0
    assert summary["antipodal_error_final_deg"] < 1e-3


def test_two_force_methods_give_the_same_behaviour(coordinated):
    # bhm-newton (damped Newton on Φ = tr(P + P⁻¹) restricted to G x = w, the default) and
    # bhm (the paper's projected gradient flow on the same Φ): the same optimum reached by
    # different algorithms, so the loop must behave alike, forces included.
    _, _, newton, _ = coordinated
    assert DEFAULT_METHOD == "bhm-newton"
    _, _, bhm, summary = _run(ExperimentConfig(method="bhm", duration=1.5, move_time=2.5))
    k = len(bhm["time"])
    assert not summary["dropped"] and summary["solver_failures"] == 0
    np.testing.assert_allclose(bhm["object_position"], newton["object_position"][:k], atol=5e-4)
    np.testing.assert_allclose(bhm["alpha_o"], newton["alpha_o"][:k], atol=math.radians(0.1))
    np.testing.assert_allclose(bhm["x_desired"], newton["x_desired"][:k], rtol=0.01, atol=1e-3)
    np.testing.assert_allclose(bhm["normal_force"], newton["normal_force"][:k], rtol=0.01)


def test_a_different_force_objective_changes_the_forces_not_the_motion(coordinated):
    # socp minimises Σ f_n (on the cone boundary); the BHM Φ keeps a margin inside the cones
    # and squeezes harder.  The motion — object path and contact rolling — does not
    # depend on the force distribution, and both hold the ball.
    _, _, bhm, bhm_summary = coordinated
    _, _, socp, summary = _run(ExperimentConfig(method="socp", duration=1.5, move_time=2.5))
    k = len(socp["time"])
    assert not summary["dropped"]
    np.testing.assert_allclose(socp["object_position"], bhm["object_position"][:k], atol=5e-4)
    np.testing.assert_allclose(socp["alpha_o"], bhm["alpha_o"][:k], atol=math.radians(0.1))
    settled = socp["time"] > 0.3
    assert np.all(bhm["normal_force"][:k][settled] > socp["normal_force"][settled])
    assert bhm_summary["max_friction_ratio"] < summary["max_friction_ratio"] < 0.95


def test_three_finger_hand_lifts_and_turns_the_ball():
    config = ExperimentConfig.three_finger(duration=3.0, move_time=2.5)
    _, _, _series, summary = _run(config)
    assert not summary["dropped"]
    assert summary["object_position_error_final_m"] < 2e-3
    assert summary["object_rotation_error_final_deg"] < 1.0
    assert summary["object_lift_final_m"] == pytest.approx(0.05, abs=2e-3)
    assert summary["max_friction_ratio"] < 0.95
    assert summary["max_slip_m"] < 2e-3


def test_loop_survives_sensor_noise_and_latency():
    noise = SensorNoise(position=1e-4, normal=0.002, force=0.01, seed=1)
    _, _, _, summary = _run(ExperimentConfig(duration=1.5, move_time=2.5, noise=noise, latency=1))
    assert not summary["dropped"]
    assert summary["max_friction_ratio"] < 0.95


@pytest.mark.parametrize(
    "bad, field",
    [
        ({"method": "nope"}, "method"),
        ({"law": "both"}, "law"),
        ({"duration": 0.0}, "duration"),
        ({"duration": -1.0}, "duration"),
        ({"scenario": "x"}, "scenario"),
        ({"friction_margin": 1.5}, "friction_margin"),
    ],
)
def test_bad_configuration_names_the_field(bad, field):
    with pytest.raises(ValueError, match=field):
        ExperimentConfig(**bad)


def test_the_heap_is_frozen_during_a_run_and_only_then():
    """No collection walks the setup heap inside a tick (sim.loop.frozen_heap): every tick
    runs on a frozen heap that grows by the tick's log record; after the run it is unfrozen,
    and a heap the caller froze stays as the caller left it."""
    import gc

    scenario = experiment.build(ExperimentConfig(duration=0.02))
    loop = make_loop(scenario)
    frozen: list[int] = []
    gc.collect()
    assert gc.get_freeze_count() == 0
    log = loop.run(0.02, on_tick=lambda _: frozen.append(gc.get_freeze_count()))
    assert len(frozen) == len(log.ticks) == 10 and frozen[0] > 0
    assert all(b > a for a, b in itertools.pairwise(frozen))  # each tick's record is frozen too
    assert gc.get_freeze_count() == 0
    gc.freeze()
    try:
        before = gc.get_freeze_count()
        loop.run(0.02, on_tick=lambda _: frozen.append(gc.get_freeze_count()))
        # Nothing frozen or unfrozen by the run (frozen objects may still be freed).
        assert max(frozen[10:]) <= before and 0 < gc.get_freeze_count() <= before
    finally:
        gc.unfreeze()
