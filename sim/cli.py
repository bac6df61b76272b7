"""``cosam demo``: the closed-loop CoSAM² simulation (docs/simulation.md).

``cosam demo`` runs the paper's Section 5 experiment (two flat fingertips roll a ball
to an antipodal grasp while lifting it 100 mm); ``--scenario three-finger`` runs the
articulated hand lifting a ball 50 mm and turning it 30°; ``--scenario allegro-like``
and ``--hand FILE.xml --hand-spec SPEC.toml`` run a loaded hand (docs/hands.md).  It
prints a summary table and writes into ``--out``: ``summary.json``, ``timeseries.csv``,
the PNG figures (:mod:`sim.plots`) and, with ``--video``, ``video.mp4`` (``video.gif``
without imageio-ffmpeg).  The exit code is 1 when the
object was dropped or the run aborted (no force solution for too long), and with ``--check`` also when any pass
bar of the scenario is missed (:func:`failed_pass_bars`).  Everything is written to a
temporary folder next to ``--out`` and moved into place only when complete.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

#: The project's pass bars, shown next to the measured values.
PASS_BARS = {
    "object_position_error_final_m": ("≤", 0.002),
    "antipodal_error_final_deg": ("≤", 1.0),
    "force_tracking_error_rel": ("≤", 0.10),
    "max_friction_ratio": ("<", 0.95),
    "max_slip_m": ("≤", 0.002),
}


def _bars(scenario: str) -> dict:
    """The pass bars that apply to ``scenario``: the antipodal one only with two fingers;
    a loaded hand's own (docs/hands.md)."""
    from sim.hands.defaults import HAND_PASS_BARS, HAND_SCENARIO, USER_HAND

    if scenario in (HAND_SCENARIO, USER_HAND):
        return HAND_PASS_BARS
    return {
        k: v
        for k, v in PASS_BARS.items()
        if k != "antipodal_error_final_deg" or scenario == "section-5"
    }


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "demo",
        help="run the closed-loop hand simulation (Section 5 by default)",
        description="Run the CoSAM² pipeline in closed loop against a MuJoCo hand and report the "
        "pass-bar metrics, time series, figures and optionally a video.",
    )
    parser.add_argument(
        "--scenario",
        default="section-5",
        metavar="{section-5,three-finger,allegro-like}",
        help="section-5 (default): two flat fingertips, 100 mm lift; three-finger: "
        "articulated hand, 50 mm lift and 30° turn",
    )
    parser.add_argument(
        "--method",
        default=None,
        help="grasp_forces method of the Grasping Force Generator (default bhm-newton; "
        "bhm is the paper's gradient flow on the same objective)",
    )
    parser.add_argument(
        "--law",
        default=None,
        metavar="{coordinated,individual}",
        help="coordinated (eqs. 5-7) or individual (eq. 4) motion law (default: coordinated "
        "for section-5, individual for three-finger)",
    )
    parser.add_argument(
        "--lam",
        type=float,
        default=None,
        help="step size λ of eq. (7) in 1/s (default 0.1 for section-5; 0 for three-finger, "
        "whose individual law does not use it)",
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        help="simulated seconds after the grasp is acquired (default 10 for section-5, 6 for three-finger)",
    )
    gains = parser.add_argument_group(
        "controller gains",
        'defaults that differ from the paper\'s Section 5 (docs/simulation.md, "Default gains")',
    )
    gains.add_argument(
        "--k-normal",
        type=float,
        default=None,
        metavar="K",
        help="compliance gain K_c[2][2] of eq. (22), (m/s)/N (default 0.0071, stable up to 80 ms of "
        "sensor delay with a 45° margin; the paper's 0.02 up to 57 ms)",
    )
    gains.add_argument(
        "--feedback-gain",
        type=float,
        default=None,
        metavar="KP",
        help="object-pose feedback k_p of the Object Motion Generator, 1/s (default 0.5)",
    )
    disturbances = parser.add_argument_group(
        "disturbances and model mismatch",
        "sensor noise and delay, pushes, physics that differ from the "
        "controller's model, injected solver failures (docs/simulation.md)",
    )
    disturbances.add_argument(
        "--noise",
        metavar="CHANNEL=SIGMA,...",
        help="Gaussian sensor noise per channel: object_position (m), position (tactile "
        "point, m), normal (rad), force (N), seed; e.g. object_position=0.001,force=0.2",
    )
    disturbances.add_argument(
        "--latency",
        type=int,
        default=None,
        metavar="TICKS",
        help="sensor delay in control ticks (default 0)",
    )
    disturbances.add_argument(
        "--push",
        action="append",
        default=[],
        metavar="T0,DURATION,FX,FY,FZ[,TX,TY,TZ]",
        help="a wrench on the object (N, N·m, palm frame) for DURATION s from task time "
        "T0; repeatable",
    )
    disturbances.add_argument(
        "--mass-scale",
        type=float,
        default=None,
        metavar="F",
        help="the simulated object's mass and inertia × F; the controller keeps the nominal mass",
    )
    disturbances.add_argument(
        "--physics-mu",
        type=float,
        default=None,
        metavar="MU",
        help="the simulated friction coefficient; the controller keeps its own μ",
    )
    disturbances.add_argument(
        "--fail-every",
        type=int,
        default=None,
        metavar="N",
        help="make every N-th force-solver call fail (a test of the fallback chain)",
    )
    disturbances.add_argument(
        "--fail-kind",
        default=None,
        metavar="{error,exception,nan,max_iter,time_limit}",
        help="how an injected failure looks (default error)",
    )
    parser.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    parser.add_argument(
        "--video",
        action="store_true",
        help="also render video.mp4 (headless, MUJOCO_GL=egl; video.gif without imageio-ffmpeg)",
    )
    parser.add_argument(
        "--check",
        action="store_true",
        help="exit 1 when any pass bar of the scenario fails (printing which), not only on a drop or abort",
    )
    parser.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress bar (it is shown only when stderr is a terminal)",
    )
    from sim.hands.demo import add_hand_options

    add_hand_options(parser)
    parser.set_defaults(func=run)


def _config(args):
    from functools import partial

    from sim.config import SCENARIOS, ExperimentConfig
    from sim.options import config_changes, configured

    if args.scenario not in SCENARIOS:
        raise ValueError(f"--scenario must be one of {', '.join(SCENARIOS)}, got {args.scenario!r}")
    if args.scenario == "three-finger" and args.law == "coordinated":
        raise ValueError(
            "--law coordinated needs 6-DOF fingers; the three-finger hand's 3-joint fingers "
            "run the individual law (docs/simulation.md)"
        )
    factory = partial(ExperimentConfig.for_scenario, args.scenario)
    return configured(factory, config_changes(args))


def _prepare_out(out: Path) -> Path:
    """Check ``--out`` and make the temporary folder the results are written to."""
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} exists and is not a folder")
    parent = out.resolve().parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        return Path(tempfile.mkdtemp(prefix=f".{out.name}-", dir=parent))
    except OSError as exc:
        raise ValueError(f"--out {out} is not writable: {exc.strerror or exc}") from None


def _publish(tmp: Path, out: Path) -> None:
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)  # mkdtemp makes it private
    if out.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}-old-", dir=out.resolve().parent))
        os.replace(out, old / out.name)
        os.replace(tmp, out)
        shutil.rmtree(old)
    else:
        os.replace(tmp, out)


def failed_pass_bars(summary: dict) -> list[str]:
    """The scenario's pass bars that ``summary`` misses, one line each (empty: all met).

    Every bar of :data:`PASS_BARS` applies, except the antipodal one on a hand with more
    than two fingers; a bar whose metric was not measured (None: the run aborted, or
    ended before the force-tracking window) counts as missed."""
    failed = []
    if summary["dropped"]:
        failed.append(
            f"dropped: {summary.get('drop_detail') or summary.get('drop_reason') or 'yes'} (bar: never)"
        )
    if summary["aborted"]:
        failed.append(f"aborted: {summary.get('abort_reason') or 'yes'} (bar: never)")
    for key, (op, bound) in _bars(summary["scenario"]).items():
        value = summary.get(key)
        if value is None:
            failed.append(f"{key}: not measured (bar {op} {bound:g})")
        elif not (value <= bound if op == "≤" else value < bound):
            failed.append(f"{key} = {value:.4g} (bar {op} {bound:g})")
    return failed


def _fmt(value) -> str:
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def format_summary(summary: dict) -> str:
    """The table printed at the end of a run."""
    rows = [
        ("scenario", summary["scenario"], ""),
        ("method / law / λ", f"{summary['method']} / {summary['law']} / {summary['lam']:g}", ""),
        (
            "control rate (Hz) / physics step (s)",
            f"{summary['control_rate_hz']:g} / {summary['physics_timestep_s']:g}",
            "",
        ),
        ("dropped", summary.get("drop_detail") or summary["dropped"], "no"),
        ("aborted (no force solution)", summary["aborted"], "no"),
    ]
    bars = _bars(summary["scenario"])
    for key in (
        "object_position_error_final_m",
        "object_rotation_error_final_deg",
        "antipodal_error_final_deg",
        "force_tracking_error_rel",
        "max_friction_ratio",
        "max_slip_m",
        "quality_initial",
        "quality_final",
        "solver_failures",
    ):
        bar = bars.get(key)
        rows.append((key, summary.get(key), f"{bar[0]} {bar[1]:g}" if bar else ""))
    answered = ", ".join(f"{rung} {n}" for rung, n in summary["fallbacks"].items() if n)
    rows += [
        ("fallbacks (ticks by rung)", answered or "none", ""),
        ("longest_failure_streak", summary["longest_failure_streak"], ""),
    ]
    width = max(len(r[0]) for r in rows)
    lines = [f"{'metric':<{width}}  {'value':>14}  pass bar", "-" * (width + 28)]
    lines += [f"{name:<{width}}  {_fmt(value):>14}  {bar}" for name, value, bar in rows]
    return "\n".join(lines)


def run(args) -> int:
    from tqdm import tqdm

    from sim import experiment, scenarios
    from sim.hands.demo import run_demo, uses_hand

    if uses_hand(args):
        return _run_in_out(args, run_demo)
    config = _config(args)
    out = Path(args.out)
    tmp = _prepare_out(out)
    try:
        scenario = scenarios.build(config)
        loop = scenarios.make_loop(scenario)
        recorder = None
        if args.video:
            from sim.video import VideoRecorder

            recorder = VideoRecorder(loop.physics)
        # disable=None: a bar only when stderr is a terminal, so logs and pipes (CI) get
        # no carriage-return updates; the summary table is printed either way.
        bar = tqdm(
            total=round(config.duration / loop.control_dt),
            unit="tick",
            disable=True if args.no_progress else None,
            mininterval=0.5,
            desc=f"{config.scenario} ({config.method}, {config.law})",
        )

        def on_tick(current) -> None:
            bar.update(1)
            if recorder is not None:
                recorder(current)

        log = loop.run(config.duration, on_tick)
        bar.close()
        extra: tuple[str, ...] = ()
        if recorder is not None:
            extra = (recorder.write(tmp / "video.mp4").name,)
            recorder.close()
        summary = experiment.write_results(scenario, log, tmp, extra)
        _publish(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return _report(args, summary, out)


def _run_in_out(args, run_into) -> int:
    """``run_into(args, folder)`` writing into ``--out`` (loaded hands, docs/hands.md)."""
    out = Path(args.out)
    tmp = _prepare_out(out)
    try:
        summary = run_into(args, tmp)
        _publish(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return _report(args, summary, out)


def _report(args, summary: dict, out: Path) -> int:
    """Print the summary table (and the ``--check`` verdict); the exit code."""
    print(format_summary(summary))
    print(f"wrote {', '.join(summary['files'])} to {out}")
    if summary["aborted"]:
        print(f"run aborted: {summary['abort_reason']}")
    if args.check:
        failed = failed_pass_bars(summary)
        if failed:
            print(f"check: {len(failed)} pass bar(s) failed:")
            for line in failed:
                print(f"  {line}")
            return 1
        print("check: all pass bars met")
    return 1 if summary["dropped"] or summary["aborted"] else 0
