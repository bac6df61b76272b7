"""``cosam bench {solvers,projection,loop,all}``: the benchmarks of docs/benchmarks.md, one command each.

Every command writes a markdown table, a CSV and a JSON file (plus plots where there
are curves) under ``--out`` and prints the table; ``--quick`` is a smoke run of a few
seconds to a minute. ``cosam bench all --out docs/benchmarks`` regenerates every
result the docs show.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from cosam.cli import CLIError

DEFAULT_OUT = Path("bench-results")


def _common(parser: argparse.ArgumentParser, json_option: bool = True) -> None:
    parser.add_argument("--quick", action="store_true", help="a smoke run: few sizes, few repeats")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT})")
    if json_option:
        parser.add_argument("--json", type=Path, default=None, metavar="FILE",
                            help="write the JSON records here instead of OUT/<bench>.json")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _ints(text: str) -> tuple[int, ...]:
    try:
        values = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise CLIError(f"expected comma-separated integers, got {text!r}") from None
    if not values or min(values) < 2:
        raise CLIError(f"every k must be an integer ≥ 2, got {text!r}")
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


def run_solvers(args: argparse.Namespace) -> int:
    """``cosam bench solvers``: every method and backend on random grasps (benchmarks.solvers)."""
    from benchmarks import solvers, solvers_report

    changes = {}
    if args.k is not None:
        changes["ks"] = _ints(args.k)
    if args.methods is not None:
        changes["methods"] = _names(args.methods)
    settings = solvers.Settings.quick(**changes) if args.quick else solvers.Settings(**changes)
    info, text = _machine()
    result = solvers.run(settings, progress=not args.no_progress)
    if not result.records:
        raise CLIError("nothing was measured (no method or no force-closure size selected)")
    paths = solvers_report.write(result, info, text, args.out, args.json)
    _report(paths, paths[0])
    return 0


def run_projection(args: argparse.Namespace) -> int:
    """``cosam bench projection``: forming the BHM projection, direct vs block vs reduced (benchmarks.projection)."""
    from benchmarks import projection

    if args.k_max < 2:
        raise CLIError(f"--k-max must be ≥ 2, got {args.k_max}")
    ks, repeats, budget = ((2, 3, 4), 5, 0.5) if args.quick else (range(2, args.k_max + 1), 20, 3.0)
    info, text = _machine()
    records = projection.run(ks, repeats, budget, progress=not args.no_progress)
    paths = projection.write(records, info, text, args.out, args.json)
    _report(paths, paths[0])
    return 0


def run_loop(args: argparse.Namespace) -> int:
    """``cosam bench loop``: the controller's per-tick cost, by module, with and without physics (benchmarks.loop)."""
    from benchmarks import loop
    from grasp_forces import available_methods

    methods = _names(args.methods)
    unknown = set(methods) - set(available_methods())
    if unknown or not methods:
        raise CLIError(f"--methods: unknown method(s) {sorted(unknown)}; registered: {sorted(available_methods())}")
    if not args.duration > 0:
        raise CLIError(f"--duration must be positive, got {args.duration}")
    duration = 0.1 if args.quick else args.duration
    info, text = _machine()
    records = loop.run(methods=methods[:1] if args.quick else methods, duration=duration,
                       progress=not args.no_progress)
    paths = loop.write(records, info, text, args.out, args.json)
    _report(paths, paths[0])
    return 0


def run_all(args: argparse.Namespace) -> int:
    """``cosam bench all``: the three benchmarks with their default settings, into one folder."""
    for func, extra in ((run_solvers, {"k": None, "methods": None}), (run_projection, {"k_max": 10}),
                        (run_loop, {"methods": "bhm-newton,socp", "duration": 2.0})):
        func(argparse.Namespace(**vars(args), json=None, **extra))
    return 0


def add_parser(subparsers) -> None:
    """Add ``bench`` and its sub-subcommands to the ``cosam`` parser."""
    bench = subparsers.add_parser("bench", help="benchmarks: solvers, BHM projection, control loop",
                                  description=__doc__.splitlines()[0])
    commands = bench.add_subparsers(dest="bench_command", metavar="BENCH", required=True)

    solvers = commands.add_parser("solvers", help="every grasp-force method and backend vs k, cold and warm")
    _common(solvers)
    solvers.add_argument("--k", default=None, help="comma-separated contact counts (default 2,3,4,6,8,12,16,24,32)")
    solvers.add_argument("--methods", default=None, help="comma-separated methods (default: every registered one)")
    solvers.set_defaults(func=run_solvers)

    projection = commands.add_parser("projection", help="BHM projection: direct vs block inverse vs reduced")
    _common(projection)
    projection.add_argument("--k-max", type=int, default=10, help="largest number of soft fingers (default 10)")
    projection.set_defaults(func=run_projection)

    loop = commands.add_parser("loop", help="per-tick controller cost by module, with and without physics")
    _common(loop)
    loop.add_argument("--methods", default="bhm-newton,socp", help="force methods to run the controller with")
    loop.add_argument("--duration", type=float, default=2.0, help="simulated seconds per run (default 2)")
    loop.set_defaults(func=run_loop)

    every = commands.add_parser("all", help="solvers, projection and loop into one folder (regenerates the docs)")
    _common(every, json_option=False)
    every.set_defaults(func=run_all)
