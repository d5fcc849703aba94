"""Every error gaitlab raises on purpose.

Each message names the thing that is wrong and says how to fix it, in one line.
Only the CLI turns these into a printed line and an exit code; library code raises.
"""

from __future__ import annotations

import argparse
import difflib
from collections.abc import Callable, Iterable
from typing import Any, NoReturn


class GaitlabError(Exception):
    """Base class: a problem the user can fix (bad config, bad file, missing plugin)."""

    exit_code = 2

    def __reduce__(self) -> tuple[Callable[[str, str, str], GaitlabError], tuple[str, str, str]]:
        # Rebuilt from the finished message, not the constructor's arguments: an error raised in a
        # sweep's or benchmark's worker process is pickled to the parent, and subclasses take other
        # arguments than Exception does.
        return (_rebuilt, (type(self).__module__, type(self).__qualname__, str(self)))


def _rebuilt(module: str, qualname: str, message: str) -> GaitlabError:
    """A GaitlabError of the given class carrying ``message``, without calling its constructor."""
    import importlib

    cls = getattr(importlib.import_module(module), qualname)
    error: GaitlabError = cls.__new__(cls)
    Exception.__init__(error, message)
    return error


class ConfigError(GaitlabError):
    """A config value has the wrong type, is out of range, or cannot be composed."""


class PluginError(GaitlabError):
    """A plugin failed to load, broke its contract, or clashes with another plugin."""


class UnknownPluginError(PluginError):
    """A config names a plugin that is not installed."""

    def __init__(self, kind: str, name: str, available: Iterable[str]):
        available = sorted(available)
        self.kind, self.name, self.available = kind, name, available
        super().__init__(f"unknown {kind} {name!r}{did_you_mean(name, available)}; "
                         f"available: {', '.join(available) or 'none'} "
                         f"(choose one with {kind}=NAME; `gaitlab plugins` lists them)")


class ContractBreach(PluginError):
    """A plugin breaks a rule of its contract (:mod:`gaitlab.checks`; docs/plugins.md lists them)."""

    def __init__(self, kind: str, plugin: str, rule: str, detail: str):
        self.kind, self.plugin, self.rule, self.detail = kind, plugin, rule, detail
        super().__init__(f"{kind} {plugin!r} breaks the rule '{rule}': {detail}")


class PluginConflictError(PluginError):
    """Two installed distributions register a plugin of one kind under one name."""


class OptimiserError(GaitlabError):
    """An optimiser was told something it cannot use (wrong shape, outside the cube, NaN)."""


class RobotError(GaitlabError):
    """The robot backend cannot run: wrong model, unreachable hardware, bad joint table."""


class LinkFaultError(RobotError):
    """The link to the robot failed during a trial and the robot's own recovery gave up on it.

    The runner records the trial with outcome ``link_fault`` and applies its outcome policy;
    ``faults`` (as :attr:`gaitlab.Telemetry.faults`: each a dict with at least ``fault``) go in
    the attempt's record.
    """

    def __init__(self, message: str, faults: list[dict[str, Any]] | None = None):
        super().__init__(message)
        self.faults = list(faults or [])


class RecordError(GaitlabError):
    """A trial record cannot be written or read."""


class RecordedSettingError(ConfigError):
    """A setting does not fit the file it names: a map that is not there, or asked for more than it
    holds (``optimiser.batches=99`` of a map of 3 batches).

    Its message is the fix of a value given on the command line; ``recorded`` says it for a value
    a run recorded as it started (what a resume or a replay builds from): the file has moved or
    changed since, so the fix is to name where the run's file is now, not another setting."""

    def __init__(self, message: str, recorded: str):
        super().__init__(message)
        self.recorded = recorded

    def as_recorded(self) -> RecordError:
        """The error as a resume or a replay says it (``recorded``; this message when it was lost
        on its way from another process)."""
        return RecordError(getattr(self, "recorded", str(self)))


class SweepError(GaitlabError):
    """Jobs of a sweep failed (each said why when it did); the sweep's other jobs ran."""


def did_you_mean(name: str, candidates: Iterable[str], cutoff: float = 0.5) -> str:
    """Return ' (did you mean X?)' for the closest candidate, or '' when none is ``cutoff`` close."""
    close = closest(name, candidates, cutoff)
    return f" (did you mean {close!r}?)" if close else ""


def closest(name: str, candidates: Iterable[str], cutoff: float = 0.5) -> str | None:
    """The candidate most like ``name`` (difflib's ratio at least ``cutoff``), if any."""
    close = difflib.get_close_matches(name, list(candidates), n=1, cutoff=cutoff)
    return close[0] if close else None


class CommandParser(argparse.ArgumentParser):
    """argparse for gaitlab's commands: a usage error is a :class:`ConfigError` (one line, exit 2)."""

    def error(self, message: str) -> NoReturn:
        raise ConfigError(f"{self.prog}: {message}; `{self.prog} --help` shows how to use it")
