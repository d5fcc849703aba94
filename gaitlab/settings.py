"""Typed, range-checked settings.

A plugin's ``Config`` is a plain dataclass. Hydra's ConfigStore checks types as configs are
composed (``gait.steps=five`` fails there); :func:`setting` adds the range or the choices a
value must respect, and :func:`check_config` enforces them before any trial runs.
"""

from __future__ import annotations

import dataclasses
from dataclasses import MISSING, dataclass, field
from typing import Any

from gaitlab.errors import ConfigError


def setting(default: Any = MISSING, *, low: float | None = None, high: float | None = None,
            choices: tuple[Any, ...] | None = None, help: str = "") -> Any:
    """A dataclass field with a documented, checked range (applied to each item of a list)."""
    meta = {"low": low, "high": high, "choices": choices, "help": help}
    if isinstance(default, (list, dict)):
        value = default
        return field(default_factory=lambda: type(value)(value), metadata=meta)
    return field(default=default, metadata=meta)


def check_config(config: Any, prefix: str) -> None:
    """Raise ConfigError naming the first key whose value breaks its declared range."""
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        key = f"{prefix}.{f.name}" if prefix else f.name
        if dataclasses.is_dataclass(value):
            check_config(value, key)
            continue
        for item in value if isinstance(value, (list, tuple)) else [value]:
            _check_value(key, item, f.metadata)


def _check_value(key: str, value: Any, meta: Any) -> None:
    choices = meta.get("choices")
    if choices is not None and value not in choices:
        raise ConfigError(f"{key}={value!r} is not allowed; choose one of {', '.join(map(str, choices))}")
    low, high = meta.get("low"), meta.get("high")
    if value is None or (low is None and high is None):
        return
    if (low is not None and value < low) or (high is not None and value > high):
        raise ConfigError(f"{key}={value} is out of range; set {key} to a value in {_range(low, high)}")


def _range(low: float | None, high: float | None) -> str:
    return f"[{'-inf' if low is None else low}, {'inf' if high is None else high}]"


def describe_range(config_cls: type, name: str) -> str:
    """The documented range of a field, for help text."""
    meta = {f.name: f.metadata for f in dataclasses.fields(config_cls)}[name]
    return _range(meta.get("low"), meta.get("high"))


# ----------------------------------------------------------------------------- run-level schema


@dataclass
class ProtocolConfig:
    """The trial protocol of seed report section 7.3, the default for every robot."""

    steps: int = setting(200, low=2, high=100_000, help="discrete joint-angle sets per cycle")
    step_period_s: float = setting(0.025, low=0.001, high=10.0, help="seconds per step")
    cycles: int = setting(3, low=1, high=1000, help="times the table is played per trial")
    rest_s: float = setting(3.0, low=0.0, high=600.0, help="rest pose after each trial")


@dataclass
class RunConfig:
    """The top level of a gaitlab run; the four plugin groups are filled by Hydra."""

    gait: Any = MISSING
    optimiser: Any = MISSING
    fitness: Any = MISSING
    robot: Any = MISSING
    protocol: ProtocolConfig = field(default_factory=ProtocolConfig)
    budget: int = setting(100, low=1, high=1_000_000, help="trials in the run")
    seed: int = setting(0, low=0, high=2**32 - 1, help="seeds the optimiser and the robot's noise")
    record: str = setting("trials.mcap", help="file name of the run's MCAP record")
    live: bool = setting(True, help="print a line per trial")


def check_run_config(config: RunConfig) -> None:
    """Check the run-level settings (plugin settings are checked by their plugins' schemas)."""
    check_config(config.protocol, "protocol")
    for key in ("budget", "seed"):
        meta = {f.name: f.metadata for f in dataclasses.fields(RunConfig)}[key]
        _check_value(key, getattr(config, key), meta)
