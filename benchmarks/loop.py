"""``cosam bench loop``: the per-tick cost of the CoSAM² controller, module by module, with and without physics.

The scenarios are the simulation's own: the Section 5 task (2 soft fingers on a ball,
:mod:`sim.experiment`), the three-finger hand (3 point contacts with friction) and the
Allegro-like hand of ``cosam demo --scenario allegro-like`` with its four-finger grasp
(:mod:`sim.hands`; MuJoCo's kinematics in the IK). The pipeline times its own modules
(``CoSAM2Pipeline(profile=True)``: per tick ``ControlCommand.timings``, docs/motion.md) —
the Object Motion Generator, the Coordinated Motion Generator, the Grasping Force
Generator (with its solver rungs, ``ForceResult.solve_time``), the Compliance Motion
Controller and the Inverse Kinematics (joint steps and the Jacobians it supplies) — and
the whole ``step``, whose remainder is the pipeline's own work (contact coordinates from
tactile data, bookkeeping). "controller" is the wall time of the call that turns the
sensed state into joint commands: ``step`` (the loaded hand's ``FeedforwardPipeline``
resolves the joint rates it feeds forward in the IK's own call, and its "feedforward
(rest)" is its work outside ``step``).

* **physics** (the headline): the closed loop in MuJoCo; a tick is the wall time between
  consecutive ticks (sensing + the controller + the physics steps of one control
  period), sensing timed separately;
* **no physics**: the sensed states recorded in that run replayed through a fresh
  pipeline (its warm starts and start times evolve as in the run), each command kept on
  the frozen heap as the loop's log keeps it (:func:`sim.loop.frozen_heap`): the same
  work as in the loop, with nothing else running between two ticks — where in the loop
  sensing and physics evict the controller's code and data from the caches.

The first :data:`WARMUP_TICKS` task ticks of each run are not measured (first calls,
caches); the compiled kernels have been loaded (or compiled) before, during the grasp
acquisition. Every part is reported by its median and 99th percentile; the control rate
a tick leaves is 1 / (median tick), and the real-time factor of the physics run is the
simulated time over the wall time of its measured ticks (≥ 1: the simulated loop keeps
up with real time).
"""

from __future__ import annotations

import argparse
import itertools
import os
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.report import format_time, markdown_table, quartiles, write_csv, write_json

#: Table name of each pipeline module (``motion.pipeline.MODULES``), in Figure 1's order.
MODULES = {
    "object motion": "object_motion",
    "coordinated motion": "coordinator",
    "force generation": "force_generator",
    "compliance": "compliance",
    "inverse kinematics": "ik",
}
#: The part of force generation spent in its solver rungs.
SOLVE = "  of which solve"
#: The scenarios and their fingers: the Section 5 pair, the three-finger hand, the
#: Allegro-like hand's four-finger grasp.
SCENARIOS = {"section-5": 2, "three-finger": 3, "allegro-like": 4}
#: The loaded hand's grasp preset (sim.hands.defaults.GRASPS).
HAND_GRASP = "four"
#: Task ticks at the start of each run that are not measured.
WARMUP_TICKS = 20
#: The lines of a markdown file between which :func:`write_docs` puts the table.
DOCS_BEGIN, DOCS_END = "<!-- cosam bench loop: begin -->", "<!-- cosam bench loop: end -->"


def parts_of(command) -> dict[str, float]:
    """The per-part seconds of one profiled tick, from its ``ControlCommand``."""
    timings = command.timings
    out = {part: timings.modules[name] for part, name in MODULES.items()}
    if command.forces.solve_time is not None:
        out[SOLVE] = command.forces.solve_time
    out["step"] = timings.step
    return out


def _timed(func: Callable, seconds: list) -> Callable:
    """``func`` appending the wall time of each call to ``seconds``."""

    def timed(*args, **kwargs):
        start = time.perf_counter()
        try:
            return func(*args, **kwargs)
        finally:
            seconds.append(time.perf_counter() - start)

    return timed


def _scenario(name: str, method: str, duration: float, folder: Path):
    """A fresh scenario ``name`` with the force ``method``; the loaded hand is written into ``folder``."""
    if name == "allegro-like":
        from sim.cli import add_parser
        from sim.hands.demo import build_from_args

        parser = argparse.ArgumentParser()
        add_parser(parser.add_subparsers())
        args = parser.parse_args(
            ["demo", "--scenario", name, "--grasp", HAND_GRASP, "--method", method]
            + ["--duration", repr(duration)]
        )
        return build_from_args(args, folder)
    from sim.experiment import ExperimentConfig, build

    return build(ExperimentConfig.for_scenario(name, method=method, duration=duration))


def _run(scenario, loop, on_tick):
    """The closed loop of ``scenario``: from the loaded hand's pre-shape and approach, else from
    the grasp acquisition."""
    from sim.hands.approach import LoadedHand
    from sim.hands.scenario import run_hand

    if isinstance(scenario.hand, LoadedHand):
        return run_hand(scenario, on_tick, loop)
    return loop.run(scenario.config.duration, on_tick=on_tick)


def with_physics(
    name: str, method: str, duration: float, folder: Path
) -> tuple[list[dict], list, dict]:
    """(measured per-tick parts, recorded sensed states, run facts) of a closed-loop run."""
    from sim.hands.scenario import FeedforwardPipeline
    from sim.scenarios import make_loop

    scenario = _scenario(name, method, duration, folder)
    scenario.pipeline.profile = True
    loop = make_loop(scenario)
    sensors = loop.sensors
    spent: list[float] = []  # the simulator's sensing (outside the pipeline) since the last tick
    sensed: list = []
    sensors.sensed_reading = _timed(sensors.sensed_reading, spent)  # type: ignore[method-assign]
    to_sensed_state = _timed(sensors.to_sensed_state, spent)

    def recording(*args, **kwargs):
        sensed.append(to_sensed_state(*args, **kwargs))
        return sensed[-1]

    sensors.to_sensed_state = recording  # type: ignore[method-assign]
    controller: list[float] = []
    loop.pipeline.step = _timed(loop.pipeline.step, controller)  # type: ignore[method-assign]
    stamps: list[float] = []
    sensing: list[float] = []
    states: list = []
    calls: list[float] = []

    def on_tick(_):
        # Called after every task tick: its sensing (since the previous tick), its controller
        # call and its sensed state.
        stamps.append(time.perf_counter())
        sensing.append(sum(spent))
        spent.clear()
        states.append(sensed[-1])
        calls.append(controller[-1])

    log = _run(scenario, loop, on_tick)
    ticks = [parts_of(record.command) for record in log.ticks[: len(stamps)]]
    for tick, seconds, call, (a, b) in zip(
        ticks[1:], sensing[1:], calls[1:], itertools.pairwise(stamps)
    ):
        tick["sensing"] = seconds
        tick["controller"] = call
        tick["tick"] = b - a
    measured = ticks[WARMUP_TICKS + 1 :]
    window = stamps[-1] - stamps[WARMUP_TICKS] if len(measured) else float("nan")
    facts = {
        "ticks": len(log.ticks),
        "dropped": log.dropped,
        "drop_reason": log.drop_reason,
        "control_dt_s": log.control_dt,
        "physics_timestep_s": log.timestep,
        "substeps": loop.substeps,
        "real_time_factor": len(measured) * log.control_dt / window,
        "feedforward": isinstance(scenario.pipeline, FeedforwardPipeline),
    }
    return measured, states, facts


def without_physics(
    name: str, method: str, duration: float, states: list, folder: Path
) -> list[dict]:
    """Measured per-tick parts of a fresh (profiling) pipeline stepped through the recorded ``states``."""
    from sim.loop import frozen_heap

    scenario = _scenario(name, method, duration, folder)
    pipeline = scenario.pipeline
    pipeline.profile = True
    dt = 1.0 / scenario.config.control_rate_hz
    ticks, commands = [], []
    # As in the loop (sim.loop.ClosedLoop.run): on the frozen heap, every command kept.
    with frozen_heap() as keep:
        for sensed in states:
            start = time.perf_counter()
            command = pipeline.step(sensed, dt)
            call = time.perf_counter() - start
            commands.append(command)
            keep()
            tick = parts_of(command)
            tick["controller"] = tick["tick"] = call
            ticks.append(tick)
    return ticks[WARMUP_TICKS:]


def _parts() -> list[str]:
    """Every part a tick is split into, in table order."""
    modules = list(MODULES)
    modules.insert(modules.index("force generation") + 1, SOLVE)
    return [
        "sensing",
        *modules,
        "pipeline (rest)",
        "step",
        "feedforward (rest)",
        "controller",
        "physics + harness (rest)",
        "tick",
    ]


def summarise(ticks: list[dict], feedforward: bool = False) -> dict:
    """Median, quartiles, 99th percentile (s) and share of the median tick of every part, plus the
    pipeline's own remainder (and with ``feedforward`` the controller's time outside ``step``)."""
    for tick in ticks:
        tick["pipeline (rest)"] = tick["step"] - sum(tick.get(p, 0.0) for p in MODULES)
        controller = tick.setdefault("controller", tick["step"])
        if controller > tick["step"] and feedforward:
            tick["feedforward (rest)"] = controller - tick["step"]
        if "sensing" in tick:
            tick["physics + harness (rest)"] = tick["tick"] - controller - tick["sensing"]
    out: dict[str, Any] = {}
    for part in _parts():
        values = [t[part] for t in ticks if part in t]
        if values:
            q1, median, q3 = quartiles(values)
            out[part] = {
                "median_s": median,
                "q1_s": q1,
                "q3_s": q3,
                "p99_s": float(np.quantile(values, 0.99)),
            }
    # A run that ended within its warm-up has no measured tick: no shares, no rate.
    median_tick = out["tick"]["median_s"] if "tick" in out else float("nan")
    for part in out.values():
        part["share"] = part["median_s"] / median_tick
    out["control_rate_hz"] = 1.0 / median_tick
    return out


def run(
    scenarios=tuple(SCENARIOS),
    methods=("bhm-newton", "socp"),
    duration: float = 2.0,
    progress: bool = True,
) -> list[dict]:
    """One record per (scenario, method, physics or not)."""
    from tqdm import tqdm

    records = []
    jobs = [(name, m) for name in scenarios for m in methods]
    with tempfile.TemporaryDirectory(prefix="cosam-bench-loop-") as tmp:
        for i, (name, method) in enumerate(
            tqdm(jobs, desc="bench loop", disable=None if progress else True)
        ):
            folder = Path(tmp) / str(i)
            ticks, states, facts = with_physics(name, method, duration, folder / "physics")
            replay = without_physics(name, method, duration, states, folder / "replay")
            feedforward = facts["feedforward"]
            common = {"scenario": name, "fingers": SCENARIOS[name], "method": method, **facts}
            records.append(
                {**common, "physics": True, "samples": len(ticks), **summarise(ticks, feedforward)}
            )
            records.append(
                {
                    **common,
                    "physics": False,
                    "samples": len(replay),
                    **summarise(replay, feedforward),
                }
            )
    return records


def table(records: list[dict]) -> str:
    """Median and 99th percentile of each part (share of the median tick), one column per
    (scenario, method, physics); the control rate and the physics run's real-time factor."""
    header = ["part"] + [
        f"{r['scenario']} ({r['fingers']} fingers), {r['method']}, "
        f"{'physics' if r['physics'] else 'no physics'}"
        for r in records
    ]
    rows = []
    for part in _parts():
        cells = [
            f"{format_time(r[part]['median_s'])} / {format_time(r[part]['p99_s'])} ({r[part]['share']:.0%})"
            if part in r
            else "–"
            for r in records
        ]
        rows.append([part, *cells])
    rows.append(["control rate", *[f"{r['control_rate_hz']:.0f} Hz" for r in records]])
    rows.append(
        [
            "real-time factor",
            *[f"{r['real_time_factor']:.2f}" if r["physics"] else "–" for r in records],
        ]
    )
    rows.append(
        [
            "ticks measured",
            *[str(r["samples"]) + (" (dropped)" if r["dropped"] else "") for r in records],
        ]
    )
    return "Each cell: median / 99th percentile (share of the median tick).\n\n" + markdown_table(
        header, rows
    )


def flat(record: dict) -> dict:
    """A record with its per-part medians as columns (for the CSV)."""
    out = {k: v for k, v in record.items() if not isinstance(v, dict)}
    out.update({f"{k}_median_s": v["median_s"] for k, v in record.items() if isinstance(v, dict)})
    out.update({f"{k}_p99_s": v["p99_s"] for k, v in record.items() if isinstance(v, dict)})
    return out


def write(records: list[dict], machine: dict, machine_text: str, out, json_path=None) -> list:
    """loop.md, loop.csv and loop.json (or ``json_path``) under ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "loop.md").write_text(f"Machine: {machine_text}\n\n{table(records)}\n")
    write_csv(out / "loop.csv", [flat(r) for r in records])
    json_path = json_path or out / "loop.json"
    write_json(json_path, {"machine": machine, "records": records})
    return [out / "loop.md", out / "loop.csv", json_path]


def tick_ok(record: dict) -> bool:
    """Sanity of a record (for the smoke test): ticks measured, parts non-negative and within the tick."""
    if "tick" not in record:
        return False
    tick = record["tick"]["median_s"]
    parts = [record[p]["median_s"] for p in MODULES if p in record]
    return (
        record["samples"] > 0
        and tick > 0
        and all(0 <= p <= tick for p in parts)
        and bool(np.isfinite(tick))
    )


def write_docs(records: list[dict], machine_text: str, command: str, path: Path) -> None:
    """Put the table of ``records``, with the machine line (the load at the start and, here,
    at the end) and the ``command`` that made it, between the :data:`DOCS_BEGIN` and
    :data:`DOCS_END` lines of the markdown file ``path``."""
    text = Path(path).read_text()
    if DOCS_BEGIN not in text or DOCS_END not in text.split(DOCS_BEGIN, 1)[1]:
        raise ValueError(f"--docs: {path} has no {DOCS_BEGIN!r} … {DOCS_END!r} block")
    head, rest = text.split(DOCS_BEGIN, 1)
    tail = rest.split(DOCS_END, 1)[1]
    load = os.getloadavg()[0]
    block = (
        f"{DOCS_BEGIN}\nCommand: `{command}`. Machine: {machine_text}; load average "
        f"{load:.2f} at the end.\n\n{table(records)}\n{DOCS_END}"
    )
    Path(path).write_text(head + block + tail)
