"""``cosam bench``: the benchmarks of docs/benchmarks.md, one subcommand each.

Every command writes a markdown table, a CSV and a JSON file (plus plots where there
are curves) under ``--out`` and prints the table; ``--quick`` is a smoke run of a few
seconds to a minute. ``cosam bench all --out docs/benchmarks`` regenerates every
result the docs show. Bad arguments raise ValueError, which ``cosam`` prints as one line.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import os
import sys
from pathlib import Path
from typing import Any

DEFAULT_OUT = Path("bench-results")
DESCRIPTION = (
    "Benchmarks of the grasp-force solvers, the BHM projection, batch evaluation and the control loop. "
    "Each command prints a markdown table and writes it with CSV and JSON records (and plots) to --out."
)


def _common(parser: argparse.ArgumentParser, json_option: bool = True) -> None:
    parser.add_argument("--quick", action="store_true", help="a smoke run: few sizes, few repeats")
    parser.add_argument(
        "--out",
        type=Path,
        default=DEFAULT_OUT,
        help=f"folder the tables, CSV, JSON and plots are written to, created if missing "
        f"(default ./{DEFAULT_OUT})",
    )
    if json_option:
        parser.add_argument(
            "--json",
            type=Path,
            default=None,
            metavar="FILE",
            help="write the JSON records here instead of OUT/<bench>.json",
        )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _ints(text: str, name: str = "--k", smallest: int = 2) -> tuple[int, ...]:
    try:
        values = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"{name}: expected comma-separated integers, got {text!r}") from None
    if not values or min(values) < smallest:
        raise ValueError(f"{name}: every value must be an integer ≥ {smallest}, got {text!r}")
    return values


def _names(text: str) -> tuple[str, ...]:
    return tuple(v.strip() for v in text.split(",") if v.strip())


def _machine() -> tuple[dict, str]:
    from benchmarks.report import machine, machine_line

    info = machine()
    return info, machine_line(info)


def _report(paths: list[Path], table_path: Path) -> None:
    print(table_path.read_text())
    print("wrote " + ", ".join(map(str, paths)))


@contextlib.contextmanager
def _native_stdout_silenced():
    """Solver libraries that print from C (HiGHS' banner) write to file descriptor 1: point it at
    the null device while they run (Python's own output is flushed first and restored after)."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def run_solvers(args: argparse.Namespace) -> int:
    """``cosam bench solvers``: every method and backend on random grasps (benchmarks.solvers), or
    ``--peers``: cosam against raw Clarabel, DAQP, cvxpy and Drake (benchmarks.peers)."""
    if getattr(args, "peers", False):
        return _run_peers(args)
    from benchmarks import solvers, solvers_report

    changes: dict[str, Any] = {}
    if args.k is not None:
        changes["ks"] = _ints(args.k)
    if args.methods is not None:
        changes["methods"] = _names(args.methods)
    settings = solvers.Settings.quick(**changes) if args.quick else solvers.Settings(**changes)
    info, text = _machine()
    with _native_stdout_silenced():
        result = solvers.run(settings, progress=not args.no_progress)
    if not result.records:
        raise ValueError(
            "--methods: nothing was measured (no method or no force-closure size selected)"
        )
    paths = solvers_report.write(result, info, text, args.out, args.json)
    _report(paths, paths[0])
    return 0


def _run_peers(args: argparse.Namespace) -> int:
    from benchmarks import peers

    settings = peers.Settings.quick() if args.quick else peers.Settings()
    if args.k is not None:
        settings = dataclasses.replace(settings, ks=_ints(args.k))
    info, text = _machine()
    records, note = peers.run(settings, progress=not args.no_progress)
    paths = peers.write(records, note, info, text, args.out, args.json)
    _report(paths, paths[0])
    return 0


def run_projection(args: argparse.Namespace) -> int:
    """``cosam bench projection``: forming the BHM projection, direct vs block vs reduced (benchmarks.projection)."""
    from benchmarks import projection

    if args.k_max < 2:
        raise ValueError(f"--k-max: must be ≥ 2, got {args.k_max}")
    ks, repeats, budget = ((2, 3, 4), 5, 0.5) if args.quick else (range(2, args.k_max + 1), 20, 3.0)
    info, text = _machine()
    records = projection.run(ks, repeats, budget, progress=not args.no_progress)
    paths = projection.write(records, info, text, args.out, args.json)
    _report(paths, paths[0])
    return 0


def run_batch(args: argparse.Namespace) -> int:
    """``cosam bench batch``: grasp_forces.batch against the per-grasp loop (benchmarks.batch)."""
    from benchmarks import batch

    ks = _ints(args.k, smallest=3)
    if args.grasps < 1:
        raise ValueError(f"--grasps: must be ≥ 1, got {args.grasps}")
    info, text = _machine()
    models = _names(args.models)
    unknown = set(models) - {"pcwf", "sf"}
    if unknown or not models:
        raise ValueError(f"--models: expected pcwf and/or sf, got {args.models!r}")
    records = batch.run(
        ks[:1] if args.quick else ks,
        200 if args.quick else args.grasps,
        models[:1] if args.quick else models,
        progress=not args.no_progress,
    )
    paths = batch.write(records, info, text, args.out, args.json)
    _report(paths, paths[0])
    return 0


def run_loop(args: argparse.Namespace) -> int:
    """``cosam bench loop``: the controller's per-tick cost, by module, with and without physics (benchmarks.loop)."""
    from benchmarks import loop
    from grasp_forces import available_methods

    methods = _names(args.methods)
    unknown = set(methods) - set(available_methods())
    if unknown or not methods:
        raise ValueError(
            f"--methods: unknown method(s) {sorted(unknown)}; registered: {sorted(available_methods())}"
        )
    scenarios = _names(args.scenarios)
    unknown = set(scenarios) - set(loop.SCENARIOS)
    if unknown or not scenarios:
        raise ValueError(
            f"--scenarios: unknown scenario(s) {sorted(unknown)}; choose from {list(loop.SCENARIOS)}"
        )
    if not args.duration > 0:
        raise ValueError(f"--duration: must be positive, got {args.duration}")
    duration = 0.1 if args.quick else args.duration
    info, text = _machine()
    records = loop.run(
        scenarios=scenarios,
        methods=methods[:1] if args.quick else methods,
        duration=duration,
        progress=not args.no_progress,
    )
    paths = loop.write(records, info, text, args.out, args.json)
    if args.docs is not None:
        command = (
            f"OPENBLAS_NUM_THREADS=1 MUJOCO_GL=egl cosam bench loop{' --quick' if args.quick else ''} "
            f"--scenarios {','.join(scenarios)} --methods {','.join(methods)} "
            f"--duration {args.duration:g} --out {args.out} --docs {args.docs}"
        )
        loop.write_docs(records, text, command, args.docs)
        paths.append(args.docs)
    _report(paths, paths[0])
    return 0


def run_all(args: argparse.Namespace) -> int:
    """``cosam bench all``: every benchmark with its default settings, into one folder."""
    for func, extra in (
        (run_solvers, {"k": None, "methods": None, "peers": False}),
        (run_solvers, {"k": None, "methods": None, "peers": True}),
        (run_projection, {"k_max": 10}),
        (run_batch, {"k": "3,4", "grasps": 10000, "models": "pcwf"}),
        (
            run_loop,
            {
                "methods": "bhm-newton,socp",
                "duration": 2.0,
                "scenarios": "section-5,three-finger,allegro-like",
            },
        ),
    ):
        func(argparse.Namespace(**vars(args), json=None, **extra))
    return 0


def add_parser(subparsers) -> None:
    """Add ``bench`` and its subcommands to the ``cosam`` parser."""
    bench = subparsers.add_parser(
        "bench",
        help="benchmarks: solvers and peers, BHM projection, batch, control loop",
        description=DESCRIPTION,
    )
    commands = bench.add_subparsers(dest="bench_command", metavar="BENCH", required=True)

    solvers = commands.add_parser(
        "solvers",
        help="every grasp-force method and backend vs k, cold and warm (--peers: against peer libraries)",
        description="Every registered method and backend on the same random force-closure grasps, cold and "
        "warm-started, with residuals and objective gaps to a reference. With --peers: cosam's "
        "solvers against raw Clarabel, DAQP called directly, cvxpy with Parameters and Drake "
        "(when pydrake is installed), each checked to the same optimum first.",
    )
    _common(solvers)
    solvers.add_argument(
        "--k",
        default=None,
        help="comma-separated contact counts "
        "(default 2,3,4,6,8,12,16,24,32; with --peers 3,4,6,8,10)",
    )
    solvers.add_argument(
        "--methods", default=None, help="comma-separated methods (default: every registered one)"
    )
    solvers.add_argument(
        "--peers", action="store_true", help="time cosam against peer libraries instead"
    )
    solvers.set_defaults(func=run_solvers)

    projection = commands.add_parser(
        "projection",
        help="BHM projection: direct vs block inverse vs reduced",
        description="Forming the projection of the BHM gradient flow three ways (direct inverse, block inverse, "
        "reduced coordinates) for 2 to --k-max soft fingers.",
    )
    _common(projection)
    projection.add_argument(
        "--k-max", type=int, default=10, help="largest number of soft fingers (default 10)"
    )
    projection.set_defaults(func=run_projection)

    batch = commands.add_parser(
        "batch",
        help="batch evaluation of N grasps vs the per-grasp loop",
        description="grasp_forces.batch.evaluate on N random grasps (force-closure verdict and margin, BHM "
        "forces, min-Σf_n forces) against the per-grasp loop on the same grasps, which also checks "
        "the batch answers.",
    )
    _common(batch)
    batch.add_argument("--k", default="3,4", help="comma-separated contact counts (default 3,4)")
    batch.add_argument(
        "--grasps", type=int, default=10000, help="grasps per k (default 10000; 200 with --quick)"
    )
    batch.add_argument(
        "--models",
        default="pcwf",
        help="comma-separated contact models, pcwf and/or sf (default pcwf)",
    )
    batch.set_defaults(func=run_batch)

    loop = commands.add_parser(
        "loop",
        help="per-tick controller cost by module, with and without physics",
        description="The CoSAM² controller's per-tick cost, module by module (median and 99th percentile), in the "
        "simulated closed loop and replayed without physics, with the loop's real-time factor.",
    )
    _common(loop)
    loop.add_argument(
        "--methods", default="bhm-newton,socp", help="force methods to run the controller with"
    )
    loop.add_argument(
        "--duration", type=float, default=2.0, help="simulated seconds per run (default 2)"
    )
    loop.add_argument(
        "--scenarios",
        default="section-5,three-finger,allegro-like",
        help="comma-separated scenarios (default: the Section 5 pair, the three-finger hand "
        "and the Allegro-like hand's four-finger grasp)",
    )
    loop.add_argument(
        "--docs",
        type=Path,
        default=None,
        metavar="FILE.md",
        help="also put the table, the machine line and the command into FILE.md, between "
        "its '<!-- cosam bench loop: begin -->' and '<!-- cosam bench loop: end -->' lines "
        "(docs/benchmarks.md)",
    )
    loop.set_defaults(func=run_loop)

    every = commands.add_parser(
        "all",
        help="every benchmark into one folder (regenerates the docs)",
        description="solvers, solvers --peers, projection, batch and loop with their default settings into one "
        "folder: cosam bench all --out docs/benchmarks regenerates every result the docs show.",
    )
    _common(every, json_option=False)
    every.add_argument(
        "--docs",
        type=Path,
        default=None,
        metavar="FILE.md",
        help="also put the loop table into FILE.md (as cosam bench loop --docs)",
    )
    every.set_defaults(func=run_all)
