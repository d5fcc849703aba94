"""Finds the installed plugins: every entry point in the ``gaitlab`` group, built-ins included.

pluggy's own ``load_setuptools_entrypoints`` stops at the first plugin that fails to import and
does not say which distribution it came from; here each entry point loads on its own, a failure
becomes one line naming the distribution and the entry point, and every other plugin still loads.
"""

from __future__ import annotations

import dataclasses
import functools
import re
import sys
from collections.abc import Iterable
from dataclasses import dataclass
from importlib import metadata
from typing import Any

import pluggy

from gaitlab import hookspecs
from gaitlab.contracts import Fitness, Gait, Optimiser, Plugin, Robot
from gaitlab.errors import PluginConflictError, UnknownPluginError

#: plugin kind -> (registration hook, base class)
KINDS: dict[str, tuple[str, type[Plugin[Any]]]] = {
    "gait": ("gaitlab_gaits", Gait),
    "optimiser": ("gaitlab_optimisers", Optimiser),
    "fitness": ("gaitlab_fitnesses", Fitness),
    "robot": ("gaitlab_robots", Robot),
}


@dataclass(frozen=True)
class PluginInfo:
    """One registered plugin class and where it came from."""

    kind: str
    name: str
    cls: type[Any]  # a subclass of the kind's base class (Gait, Optimiser, Fitness or Robot)
    distribution: str
    version: str
    entry_point: str


@dataclass(frozen=True)
class _Source:
    distribution: str
    version: str
    entry_point: str


class Registry:
    """The plugins of one process, by kind and name."""

    def __init__(self) -> None:
        self.manager = pluggy.PluginManager(hookspecs.PROJECT)
        self.manager.add_hookspecs(hookspecs)
        self.failures: list[str] = []
        self._found: dict[str, dict[str, list[PluginInfo]]] = {kind: {} for kind in KINDS}
        self._sources: dict[str, _Source] = {}

    # ------------------------------------------------------------------ loading

    @classmethod
    def load(cls, entry_points: list[metadata.EntryPoint] | None = None) -> Registry:
        """Load every plugin of the ``gaitlab`` entry-point group (or of ``entry_points``)."""
        registry = cls()
        for ep in metadata.entry_points(group=hookspecs.PROJECT) if entry_points is None else entry_points:
            registry._register_entry_point(ep)
        registry._validate_hooks()
        registry._collect_classes()
        return registry

    def _register_entry_point(self, ep: metadata.EntryPoint) -> None:
        source = _source_of(ep)
        plugin_id = f"{source.distribution}:{ep.name}"
        try:
            module = ep.load()
            self.manager.register(module, name=plugin_id)
        except Exception as exc:  # a broken plugin must not take the others down
            self._fail(source, f"failed to load: {type(exc).__name__}: {exc}")
            return
        self._sources[plugin_id] = source

    def _validate_hooks(self) -> None:
        """Drop (and report) plugins whose hook names match no hookspec, e.g. a typo."""
        while True:
            try:
                self.manager.check_pending()
                return
            except pluggy.PluginValidationError as exc:
                plugin_id = self.manager.get_name(exc.plugin) or ""
                self.manager.unregister(exc.plugin)
                self._fail(self._sources.pop(plugin_id), f"is invalid: {exc}")

    def _collect_classes(self) -> None:
        for kind, (hook_name, base) in KINDS.items():
            for impl in getattr(self.manager.hook, hook_name).get_hookimpls():
                source = self._sources[impl.plugin_name]
                for plugin_cls in self._call(impl, source):
                    self._add(kind, base, plugin_cls, source)

    def _call(self, impl: Any, source: _Source) -> list[Any]:
        try:
            return list(impl.function() or [])
        except Exception as exc:
            self._fail(source, f"raised in {impl.function.__name__}(): {type(exc).__name__}: {exc}")
            return []

    def _add(self, kind: str, base: type, plugin_cls: Any, source: _Source) -> None:
        problem = _contract_problem(plugin_cls, base)
        if problem:
            self._fail(source, f"registers {plugin_cls!r} as a {kind}, but {problem}")
            return
        info = PluginInfo(kind, plugin_cls.name, plugin_cls, source.distribution, source.version,
                          source.entry_point)
        self._found[kind].setdefault(plugin_cls.name, []).append(info)

    def _fail(self, source: _Source, what: str) -> None:
        self.failures.append(f"gaitlab plugin {source.entry_point!r} from distribution "
                             f"{source.distribution} {source.version} {what}")

    # ------------------------------------------------------------------ lookup

    def names(self, kind: str) -> list[str]:
        return sorted(self._found[kind])

    def get(self, kind: str, name: str) -> PluginInfo:
        """The plugin of ``kind`` registered as ``name``; clear errors for unknown or clashing names."""
        candidates = self._found[kind].get(name)
        if not candidates:
            raise UnknownPluginError(kind, name, self.names(kind))
        if len(candidates) > 1:
            owners = " and ".join(f"{c.distribution} {c.version} ({c.entry_point})" for c in candidates)
            raise PluginConflictError(f"two {kind} plugins are named {name!r}: {owners}; "
                                      f"uninstall one of them (pip uninstall ...)")
        return candidates[0]

    def all_named(self, kind: str, name: str) -> list[PluginInfo]:
        """Every plugin of ``kind`` registered as ``name`` (more than one is a conflict)."""
        return list(self._found[kind].get(name, []))

    def all(self) -> list[PluginInfo]:
        """Every registered plugin (clashing names included), sorted by kind and name."""
        found = [info for kind in KINDS for infos in self._found[kind].values() for info in infos]
        return sorted(found, key=lambda i: (list(KINDS).index(i.kind), i.name, i.distribution))

    def check_choices(self, overrides: Iterable[str]) -> None:
        """Refuse a plain ``kind=NAME`` (or sweep ``kind=A,B``) override naming no installed plugin.

        It reads the command line's text alone, so the commonest typo is refused without
        composing a config; anything less plain is left to the composition's own check.
        """
        for override in overrides:
            choice = _CHOICE.fullmatch(override)
            if choice is None or choice["kind"] not in KINDS:
                continue
            for name in choice["names"].split(","):
                if name not in self._found[choice["kind"]]:
                    raise UnknownPluginError(choice["kind"], name, self.names(choice["kind"]))

    def warn_failures(self, stream: Any = None) -> None:
        for line in self.failures:
            print(line, file=stream or sys.stderr)


_CHOICE = re.compile(r"(?P<kind>\w+)=(?P<names>[\w.-]+(?:,[\w.-]+)*)")


def _source_of(ep: metadata.EntryPoint) -> _Source:
    dist = getattr(ep, "dist", None)
    name, version = _name_and_version(dist) if dist is not None else ("unknown", "?")
    return _Source(name, version, f"{ep.name} = {ep.value}")


@functools.lru_cache(maxsize=None)
def _name_and_version(dist: metadata.Distribution) -> tuple[str, str]:
    # Each read parses the distribution's METADATA file (its long README included), and every
    # entry point of a distribution shares one Distribution: read it once, not twice per plugin.
    meta = dist.metadata
    return meta["Name"], meta["Version"]


def _contract_problem(plugin_cls: object, base: type) -> str:
    if not (isinstance(plugin_cls, type) and issubclass(plugin_cls, base)):
        return f"it is not a subclass of gaitlab.{base.__name__}"
    name = getattr(plugin_cls, "name", None)
    if not isinstance(name, str) or not name:
        return "it has no string `name`"
    if not dataclasses.is_dataclass(getattr(plugin_cls, "Config", None)):
        return "its `Config` is not a dataclass"
    return ""
