"""Short full-loop runs of the Allegro-like hand, loaded through its file path: the first
1–1.5 s of the tripod, four-finger and pinch lifts (individual law, 500 Hz control, 1 ms
physics, kp 10 and damping 1) against the pass bars (docs/hands.md)."""

from __future__ import annotations

import argparse

import pytest

from sim.cli import add_parser
from sim.disturbances import FailingSolver, Push
from sim.hands.demo import build_from_args, run_demo
from sim.scenarios import make_loop


def demo_args(*options):
    """``cosam demo --scenario allegro-like`` with ``options``, parsed by the CLI's own parser."""
    parser = argparse.ArgumentParser()
    add_parser(parser.add_subparsers())
    return parser.parse_args(["demo", "--scenario", "allegro-like", *options])


def demo(folder, *options):
    """``cosam demo --scenario allegro-like`` with ``options``, run into ``folder``: its summary."""
    return run_demo(demo_args(*options), folder)


def meets_the_bars(summary):
    assert not summary["dropped"] and not summary["aborted"]
    assert summary["object_position_error_final_m"] <= 0.002
    assert summary["object_rotation_error_final_deg"] <= 1.0
    assert summary["max_slip_m"] <= 0.001
    assert summary["max_friction_ratio"] < 0.95
    assert summary["other_contacts_max_force_N"] == 0.0 and summary["contact_off_cap_ticks"] == 0


@pytest.mark.slow
@pytest.mark.parametrize("grasp, seconds", [("tripod", 1.0), ("four", 1.5)])
def test_lift_holds_the_ball(tmp_path, grasp, seconds):
    summary = demo(tmp_path, "--grasp", grasp, "--duration", str(seconds))
    meets_the_bars(summary)
    assert len(summary["fingers"]) == {"tripod": 3, "four": 4}[grasp]
    assert (tmp_path / "hand" / "allegro_like.xml").exists()


@pytest.mark.slow
def test_pinch_keeps_the_ball_from_turning_about_the_line_through_its_contacts(tmp_path):
    """The two-finger pinch (soft fingers) through the lift and 0.5 s of hold (2.5 s): the spin
    task and the torsional compliance hold the ball's rotation about the line through the
    contacts (the point-contact law let it grow to 7.5° by then) and the spin moments on
    their targets (docs/hands.md, "The pinch")."""
    summary = demo(tmp_path, "--grasp", "pinch", "--duration", "2.5")
    meets_the_bars(summary)
    assert summary["force_tracking_error_rel"] <= 0.10
    assert summary["max_cone_ratio"] < 0.5


@pytest.mark.slow
def test_coordinated_law_holds_and_beats_the_individual_law_from_a_poor_grasp(tmp_path):
    """The whole task (5 s: lift, turn, hold) from the deliberately poor tripod
    (``tripod-poor``): the coordinated law (PCWF, the default λ = 1, its steering bounded
    and stopped short of the joint limits) holds the ball within every pass bar and ends
    with a grasp clearly better than the individual law's from the same start (σ_min
    0.813 against 0.796, docs/hands.md)."""
    summaries = {}
    for law in ("individual", "coordinated"):
        summaries[law] = demo(
            tmp_path / law,
            "--grasp",
            "tripod-poor",
            "--law",
            law,
        )
        meets_the_bars(summaries[law])
        assert summaries[law]["force_tracking_error_rel"] <= 0.10
    coordinated, individual = summaries["coordinated"], summaries["individual"]
    assert coordinated["quality_initial"] == pytest.approx(individual["quality_initial"], rel=1e-9)
    assert coordinated["quality_final"] > individual["quality_final"] + 0.01


def test_the_shared_options_reach_a_loaded_hand(tmp_path):
    """Sensor noise and delay, pushes, gains and injected failures set on the command line
    are the loaded hand's configuration and loop; the built-in scenarios' mass and friction
    mismatch, which the hand's MJCF fixes, is refused by name."""
    scenario = build_from_args(
        demo_args(
            "--latency", "2", "--noise", "force=0.2,seed=3", "--push", "1,0.1,0,0,2",
            "--k-normal", "0.005", "--feedback-gain", "0.7", "--fail-every", "4",
        ),
        tmp_path,
    )  # fmt: skip
    config = scenario.config
    assert (config.latency, config.noise.force, config.noise.seed) == (2, 0.2, 3)
    assert config.pushes == (Push(1.0, 0.1, (0.0, 0.0, 2.0)),)
    assert (config.k_normal, config.feedback_gain) == (0.005, 0.7)
    assert isinstance(scenario.pipeline.force_generator.solver, FailingSolver)
    loop = make_loop(scenario)
    assert loop.config.latency == 2 and loop.sensors.noise.force == 0.2
    for option in ("--mass-scale", "--physics-mu"):
        with pytest.raises(ValueError, match=option):
            build_from_args(demo_args(option, "1.5"), tmp_path)
