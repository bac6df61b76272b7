"""``cosam demo`` on a loaded hand: ``--scenario allegro-like`` (the built-in Allegro-like
hand, written to the output folder and loaded back from there) or ``--hand FILE.xml
--hand-spec SPEC.toml`` (docs/hands.md).

The task: a ball (default 50 mm, 0.1 kg) in the preset grasp, lifted ``--lift`` (30 mm)
until 2 s, turned ``--rotate`` (20°) about the palm normal until 4 s, held until
``--duration`` (5 s).  The motion law runs with point contacts with friction (PCWF): a
soft finger's no-spin row leaves a 4-joint finger no rolling freedom (docs/motion.md);
the pinch's forces use soft fingers (docs/hands.md, "The pinch").
"""

from __future__ import annotations

import json
from pathlib import Path

from sim.hands.defaults import (
    COORDINATED_LAM,
    DURATION,
    FEEDBACK_GAIN,
    GRASPS,
    HAND_SCENARIO,
    K_NORMAL,
    LIFT,
    OBJECT_MASS,
    OBJECT_RADIUS,
    ROTATE_DEG,
    USER_HAND,
)

#: Fields of the built-in scenarios' physics mismatch that a loaded hand's MJCF fixes.
LOADED_HAND_FIXED = ("mass_scale", "physics_mu")


def add_hand_options(parser) -> None:
    """The loaded-hand options of ``cosam demo``."""
    group = parser.add_argument_group("loaded hands (docs/hands.md)")
    group.add_argument(
        "--hand",
        default=None,
        metavar="FILE.xml",
        help="an MJCF hand (default: the spec's mjcf); needs --hand-spec",
    )
    group.add_argument(
        "--hand-spec", default=None, metavar="SPEC.toml", help="the hand spec (TOML)"
    )
    group.add_argument(
        "--grasp",
        default="tripod",
        choices=tuple(GRASPS),
        help="grasp preset: the spec's first 3 (tripod; tripod-poor: a deliberately poor one), "
        "4 (four) or 2 (pinch: soft-finger contacts) fingers",
    )
    group.add_argument(
        "--object-radius",
        type=float,
        default=OBJECT_RADIUS,
        help="ball radius in m (default 0.025)",
    )
    group.add_argument(
        "--object-mass", type=float, default=OBJECT_MASS, help="ball mass in kg (default 0.1)"
    )
    group.add_argument("--lift", type=float, default=LIFT, help="lift in m (default 0.03)")
    group.add_argument(
        "--rotate",
        type=float,
        default=ROTATE_DEG,
        help="turn about the palm normal in degrees (default 20)",
    )
    group.add_argument(
        "--standoff",
        type=float,
        default=None,
        help="pre-shape fingertips this far off their contacts in m (default: the spec's, else 0.015)",
    )
    group.add_argument(
        "--approach-s",
        type=float,
        default=None,
        help="approach time from the pre-shape in s (default: the spec's, else 0.4)",
    )
    group.add_argument(
        "--viewer",
        action="store_true",
        help="follow the run in MuJoCo's interactive viewer (needs a display)",
    )


def uses_hand(args) -> bool:
    """Whether ``args`` ask for a loaded hand."""
    return args.scenario == HAND_SCENARIO or args.hand is not None or args.hand_spec is not None


def build_from_args(args, folder: Path):
    """The loaded-hand scenario of ``args`` (the built-in hand is written into ``folder``)."""
    from sim.config import ExperimentConfig
    from sim.hands.allegro import write_allegro_like
    from sim.hands.approach import Approach
    from sim.hands.loader import load_hand
    from sim.hands.scenario import build_hand_scenario
    from sim.hands.spec import read_spec
    from sim.options import config_changes, configured, option

    if args.scenario == HAND_SCENARIO:
        if args.hand or args.hand_spec:
            raise ValueError("--scenario allegro-like brings its own hand: drop --hand/--hand-spec")
        _, spec = write_allegro_like(folder / "hand")
    elif args.hand_spec is None:
        raise ValueError("--hand needs --hand-spec SPEC.toml (the fingers' joints and tips)")
    else:
        spec = Path(args.hand_spec)
    parsed = read_spec(spec)
    approach = Approach(
        parsed.approach_standoff if args.standoff is None else args.standoff,
        parsed.approach_duration if args.approach_s is None else args.approach_s,
    )
    hand = load_hand(
        parsed,
        args.hand,
        grasp=args.grasp,
        object_radius=args.object_radius,
        object_mass=args.object_mass,
        approach=approach,
    )
    given = config_changes(args)
    fixed = [option(field) for field in LOADED_HAND_FIXED if field in given]
    if fixed:
        raise ValueError(
            f"{', '.join(fixed)}: the loaded hand's MJCF sets the simulated object's mass and "
            "friction; these options apply to the built-in scenarios"
        )
    law = given.get("law", "individual")
    changes = {
        "law": law,
        "duration": DURATION,
        "k_normal": K_NORMAL,
        "feedback_gain": FEEDBACK_GAIN,
        "lam": COORDINATED_LAM if law == "coordinated" else 0.0,
        **given,
    }
    config = configured(ExperimentConfig.three_finger, changes)
    return build_hand_scenario(hand, config, lift=args.lift, rotate_deg=args.rotate)


def approach_summary(scenario) -> dict:
    """The approach's stand-off (m) and time (s), and the settle's time (s), before the
    acquisition (docs/hands.md, "Pre-shape and approach")."""
    from sim.hands.approach import LoadedHand
    from sim.hands.scenario import SETTLE_S

    hand = scenario.hand
    if not isinstance(hand, LoadedHand):
        return {}
    return {
        "approach_standoff_m": hand.approach.standoff,
        "approach_s": hand.approach.duration,
        "settle_s": SETTLE_S,
    }


def run_demo(args, folder: Path, on_tick=None) -> dict:
    """Build and run the loaded-hand demo of ``args``; write ``summary.json``,
    ``timeseries.csv``, the figures and with ``--video`` ``video.mp4`` (or ``.gif``) into
    ``folder``; return the summary."""
    from sim import metrics, plots
    from sim.experiment import plot_options
    from sim.hands.contacts import OtherContacts, off_cap_ticks
    from sim.hands.scenario import run_hand
    from sim.scenarios import make_loop

    scenario = build_from_args(args, folder)
    loop = make_loop(scenario)
    others = OtherContacts(loop.physics, scenario.hand)
    watchers: list = [others]
    recorder = viewer = None
    if args.video:
        from sim.video import VideoRecorder

        recorder = VideoRecorder(loop.physics)
        watchers.append(recorder)
    if args.viewer:
        from sim.video import LiveViewer

        viewer = LiveViewer(loop.physics)
        watchers.append(viewer)

    def tick(current) -> None:
        for watch in watchers:
            watch(current)
        if on_tick is not None:
            on_tick(current)

    try:
        log = run_hand(scenario, tick, loop)
    finally:
        if viewer is not None:
            viewer.close()
    series = metrics.time_series(scenario, log)
    summary = metrics.summary(scenario, log, series)
    summary["scenario"] = HAND_SCENARIO if args.scenario == HAND_SCENARIO else USER_HAND
    summary.update(
        others.summary(),
        contact_off_cap_ticks=off_cap_ticks(scenario.hand, log),
        grasp=args.grasp,
        fingers=[f.name for f in scenario.hand.fingers],
        **approach_summary(scenario),
    )
    files = ["summary.json"]
    if len(series["time"]):
        plots.write_csv(series, folder / "timeseries.csv")
        files += ["timeseries.csv"] + plots.write_plots(
            series, folder, None, **plot_options(scenario)
        )
    if recorder is not None:
        files.append(recorder.write(folder / "video.mp4").name)
        recorder.close()
    summary["files"] = files
    with open(folder / "summary.json", "w") as handle:
        json.dump(summary, handle, indent=2)
    return summary
