"""The demo's options as :class:`~sim.config.ExperimentConfig` fields: one reading of
``cosam demo``'s shared options for the built-in scenarios and the loaded hands
(docs/simulation.md)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import fields

from sim.config import ExperimentConfig
from sim.sensing import SensorNoise

#: Options that set the ExperimentConfig field of their name as given.
PLAIN = (
    "method",
    "law",
    "lam",
    "duration",
    "k_normal",
    "feedback_gain",
    "latency",
    "mass_scale",
    "physics_mu",
    "fail_every",
    "fail_kind",
)
#: The option of a field whose name is not the option's.
OPTIONS = {"pushes": "--push", "push": "--push"}


def option(field: str) -> str:
    """The command-line option that sets ``field``."""
    return OPTIONS.get(field, "--" + field.replace("_", "-"))


def numbers(name: str, text: str) -> list[float]:
    """``text`` as comma-separated numbers; a ValueError naming option ``name`` otherwise."""
    try:
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"{name} takes comma-separated numbers, got {text!r}") from None


def sensor_noise(text: str) -> SensorNoise:
    """``--noise CHANNEL=SIGMA,...`` as a SensorNoise."""
    names = [f.name for f in fields(SensorNoise)]
    values: dict = {}
    for item in text.split(","):
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or key not in names:
            raise ValueError(
                f"--noise takes CHANNEL=SIGMA pairs with CHANNEL one of {', '.join(names)}, got {item!r}"
            )
        try:
            values[key] = int(value) if key == "seed" else float(value)
        except ValueError:
            raise ValueError(f"--noise {key} must be a number, got {value!r}") from None
    try:
        return SensorNoise(**values)
    except ValueError as exc:
        raise as_option(exc) from None


def config_changes(args) -> dict:
    """The ExperimentConfig fields that ``args`` set (an option left out sets none)."""
    changes = {name: getattr(args, name) for name in PLAIN if getattr(args, name) is not None}
    if args.noise:
        changes["noise"] = sensor_noise(args.noise)
    if args.push:
        changes["pushes"] = [numbers("--push", text) for text in args.push]
    return changes


def configured(factory: Callable[..., ExperimentConfig], changes: dict) -> ExperimentConfig:
    """``factory(**changes)``, with ExperimentConfig's ValueError (which names the field
    first) said as the option that sets it."""
    try:
        return factory(**changes)
    except ValueError as exc:
        raise as_option(exc) from None


def as_option(exc: ValueError) -> ValueError:
    """A ValueError that names a field first (ExperimentConfig's, SensorNoise's), said as
    the option that sets it."""
    message = str(exc)
    field = message.split()[0].rstrip(":")
    if field.startswith("--"):
        return exc
    return ValueError(f"{option(field)}{message[len(field) :]}")
