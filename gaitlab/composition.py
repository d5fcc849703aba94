"""Hydra glue: plugin schemas in the ConfigStore, a check of the command line before a run, and
a check of the run's folders before Hydra writes in them.

Every registered plugin's ``Config`` dataclass becomes the config-group option ``<kind>/<name>``
(with a ``name`` field added), so ``gait=osc`` picks the plugin by its registered name and
``gait.steps=five`` fails on the schema's type. Nothing is ever imported from a dotted path in YAML.

The command line is checked by composing every job's config as Hydra will (a sweep's values one
by one) and planning the run from it: unknown keys, unresolvable interpolations, bad values and
launchers that cannot run here are refused in one line. The run's folder is checked by a Hydra
callback (:class:`RunFolderGuard`), on the very config Hydra then runs.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import errno
import itertools
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hydra import compose, initialize_config_module
from hydra.core.config_store import ConfigStore
from hydra.core.global_hydra import GlobalHydra
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import Override
from hydra.errors import HydraException
from hydra.experimental.callback import Callback
from omegaconf import DictConfig, ListConfig, OmegaConf, open_dict
from omegaconf.errors import OmegaConfBaseException

from gaitlab.contracts import Plugin, Protocol
from gaitlab.errors import ConfigError, GaitlabError, RecordError, UnknownPluginError, closest, did_you_mean
from gaitlab.registry import KINDS, PluginInfo, Registry
from gaitlab.runfolder import SWEEP_CONFIG, holder, record_name as saved_record_name
from gaitlab.settings import RunConfig, check_config, check_run_config

CONFIG_MODULE = "gaitlab.conf"
CONFIG_NAME = "config"
SCHEMA_NAME = "gaitlab_schema"


def store_schemas(registry: Registry) -> None:
    """Register the run schema and one group option per plugin in Hydra's ConfigStore."""
    store = ConfigStore.instance()
    store.store(name=SCHEMA_NAME, node=RunConfig)
    for kind in KINDS:
        for name in registry.names(kind):
            plugin_cls = registry.all_named(kind, name)[0].cls
            store.store(group=kind, name=name, node=schema_of(plugin_cls, name))


def schema_of(plugin_cls: type[Plugin[Any]], name: str) -> type:
    """The plugin's Config dataclass with a ``name`` field that records which plugin it is."""
    base = plugin_cls.Config
    frozen = base.__dataclass_params__.frozen
    return dataclasses.make_dataclass(f"{plugin_cls.__name__}Settings",
                                      [("name", str, dataclasses.field(default=name))],
                                      bases=(base,), frozen=frozen)


# ----------------------------------------------------------------------------- pre-run check


def check_overrides(overrides: list[str], registry: Registry, multirun: bool = False) -> None:
    """Fail with one line, before anything runs, on a bad override, unknown plugin, unknown key,
    unresolvable interpolation or bad value; for a sweep (``multirun``), also on a launcher
    that cannot run its jobs here.

    Sweeps (``-m gait=interp3,osc``) are checked value by value.
    """
    parsed = _parse(overrides)
    _check_shapes(parsed, multirun)
    with _hydra_context():
        _check_plugin_names(parsed, registry)
        hydra_overrides = [_text(o) for o in parsed if o.is_hydra_override()]
        for variant in _variants(parsed):
            cfg = _compose(variant + hydra_overrides, registry)
            _resolve(cfg, overrides)
            plan(_without_hydra(cfg), registry)
            if multirun:
                _check_launcher(cfg, registry)


def compose_jobs(overrides: list[str], registry: Registry) -> list[Any]:
    """The configs the overrides describe, as the jobs see them (keys checked): the first job's,
    then one per other value of each swept key (a sweep's help shows every plugin it chooses)."""
    parsed = _parse(overrides)
    with _hydra_context():
        _check_plugin_names(parsed, registry)
        hydra_overrides = [_text(o) for o in parsed if o.is_hydra_override()]
        return [_without_hydra(_compose(variant + hydra_overrides, registry)) for variant in _variants(parsed)]


def _text(override: Override) -> str:
    """The override as it was given (the parser keeps every override's text)."""
    return override.input_line or ""


def _parse(overrides: list[str]) -> list[Override]:
    try:
        return OverridesParser.create().parse_overrides(overrides)
    except HydraException as exc:
        raise ConfigError(_one_line(exc) + "; overrides look like key=value, e.g. gait=osc budget=50") from None


def _check_shapes(parsed: list[Override], multirun: bool) -> None:
    """Overrides with no key, and sweeps without ``-m``, which Hydra reports with a traceback."""
    for override in parsed:
        if not override.key_or_group:
            raise ConfigError(f"'{override.input_line}' has no key; overrides look like key=value, e.g. budget=50")
        if override.is_sweep_override() and not multirun:
            raise ConfigError(f"'{override.input_line}' is a sweep (several values); add -m to run one job per "
                              f"value (gaitlab -m {override.input_line}), or quote a value that holds a comma: "
                              f"key='\"a,b\"'")


class _hydra_context:
    """initialize_config_module, tolerating (and restoring) an already initialised Hydra."""

    def __enter__(self) -> None:
        self._previous = GlobalHydra.instance().is_initialized()
        if self._previous:
            GlobalHydra.instance().clear()
        self._init = initialize_config_module(config_module=CONFIG_MODULE, version_base=None)
        self._init.__enter__()

    def __exit__(self, *exc: object) -> None:
        self._init.__exit__(*exc)


def _check_plugin_names(parsed: list[Override], registry: Registry) -> None:
    loader = GlobalHydra.instance().config_loader()
    for override in parsed:
        kind = override.key_or_group
        if kind not in KINDS or override.package is not None or override.is_delete():
            continue
        available = loader.get_group_options(kind)
        for value in _values(override):
            if value not in available:
                raise UnknownPluginError(kind, value, available)


def _values(override: Override) -> list[str]:
    if override.is_discrete_sweep():
        return list(override.sweep_string_iterator())
    if override.is_sweep_override():
        return []  # an interval sweep is for a numeric value, not a plugin name
    return [override.get_value_element_as_str()]


def _variants(parsed: list[Override]) -> list[list[str]]:
    """Override lists to compose: every sweep's values tried with the others' first values."""
    plain = [o for o in parsed if not o.is_hydra_override()]
    choices = [[f"{o.get_key_element()}={v}" for v in _values(o)] or [] for o in plain]
    first = [c[0] for c in choices if c]
    variants = [first]
    for position, values in enumerate(choices):
        for value in values[1:]:
            variant = [c[0] for c in choices if c]
            variant[sum(1 for c in choices[:position] if c)] = value
            variants.append(variant)
    return list(k for k, _ in itertools.groupby(variants))


def _compose(overrides: list[str], registry: Registry) -> Any:
    """The config of one job, Hydra's own node included; unknown keys refused like typos.

    Hydra refuses most of them itself, with advice to add the key with ``+`` (wrong for a typo)
    and no suggestion: then the keys are checked one by one for a clearer line. A ``+key``
    Hydra adds silently, so those are always checked.
    """
    parsed = _parse(overrides)
    is_group = _group_names()
    groups = [o for o in parsed if o.package is not None or is_group(o.key_or_group)]
    keys = [o for o in parsed if o not in groups]
    try:
        cfg = _compose_or_explain(overrides, registry)
    except ConfigError:
        _check_keys(groups, keys, registry)
        raise
    _check_keys(groups, [o for o in keys if o.is_add() or o.is_force_add()], registry)
    return cfg


def _group_names() -> Callable[[str], bool]:
    """Whether a key names a config group (``gait``, ``hydra/launcher``): the groups of each parent
    folder are listed once. (Asking a key for its options scans every config source, 30-80 ms a
    key: a third of a second of every command's start-up went to telling settings from groups.)"""
    loader = GlobalHydra.instance().config_loader()
    listed: dict[str, set[str]] = {}

    def is_group(key: str) -> bool:
        parent, _, name = key.rpartition("/")
        if parent not in listed:
            listed[parent] = set(loader.list_groups(parent))
        return name in listed[parent]

    return is_group


def _check_keys(groups: list[Override], keys: list[Override], registry: Registry) -> None:
    if keys:
        base = _compose_or_explain([_text(o) for o in groups], registry)
        for override in keys:
            _check_key(override, base)


def _compose_or_explain(overrides: list[str], registry: Registry) -> Any:
    try:
        return compose(config_name=CONFIG_NAME, overrides=overrides, return_hydra_config=True)
    except (HydraException, OmegaConfBaseException, ValueError) as exc:
        missing = re.search(r"Could not find '([\w/]+)/([^']+)'", str(exc))
        if missing and missing.group(1) in KINDS:  # a default, or a preset's choice, that is not installed
            raise UnknownPluginError(missing.group(1), missing.group(2), registry.names(missing.group(1))) from None
        if missing and missing.group(1) == "hydra/launcher":
            raise ConfigError(_launcher_missing(missing.group(2))) from None
        line = _one_line(exc)
        raise ConfigError(_wrong_type(line, overrides) or line) from None


#: OmegaConf's words for a value of the wrong type -> what the setting takes, and how to write it
_TYPE_ERRORS = (
    ("is not a ListConfig, list or tuple", "is not a list", "write a list: {key}=[{value}]"),
    ("is not a valid bool", "is not true or false", "set {key}=true or {key}=false"),
    ("could not be converted to Integer", "{holds}is not a whole number", "give a whole number"),
    ("could not be converted to Float", "{holds}is not a number", "give a number"),
    ("to string", "is a list, but {key} takes one value", "give one value"),
    ("to Dict[", "is not a map of entries", "write entries: {key}='{{NAME: VALUE, ...}}'"),
    ("Cannot merge DictConfig with", "is not a map of entries", "write entries: {key}='{{NAME: VALUE, ...}}'"),
    ("is not a subclass of", "is not a map of entries", "set its entries one by one: {key}.NAME=VALUE"),
)


def _wrong_type(line: str, overrides: Sequence[str]) -> str | None:
    """A clear line for OmegaConf's "Error merging override KEY=VALUE; <why>; full_key: ..." when
    the value has the wrong type (None for any other error)."""
    found = re.match(r"Error merging override ([^=;]+)=(.*?); (.*?); full_key: (\S+)$", line)
    if found is None:
        return None
    key, value, why, full_key = found.groups()
    return _type_mismatch(key, value, why, full_key, overrides)


def _type_mismatch(key: str, value: str, why: str, full_key: str, overrides: Sequence[str]) -> str | None:
    """What ``key=value`` should have been, from OmegaConf's reason ``why`` (None: not a type error)."""
    for words, what, fix in _TYPE_ERRORS:
        if words in why:
            item = re.search(r"Value '(.*?)' of type", why)
            holds = f"holds {item.group(1)!r}, which " if item and full_key != key else ""
            kind = key.split(".", 1)[0]
            chosen = [o for o in overrides if o.startswith(f"{kind}=")] if kind in KINDS else []
            helped = f"gaitlab {chosen[-1]} --help" if chosen else "gaitlab --help"
            return (f"{key}={value} {what.format(key=key, holds=holds)}; {fix.format(key=key, value=value)} "
                    f"(`{helped}` lists what {key} takes)")
    return None


def _launcher_missing(name: str) -> str:
    installed = GlobalHydra.instance().config_loader().get_group_options("hydra/launcher")
    cluster = ("; submitit_local and submitit_slurm come with pip install 'gaitlab[cluster]'"
               if "submitit_slurm" not in installed else "")
    return (f"hydra/launcher={name} is not installed{did_you_mean(name, installed)}; installed: "
            f"{', '.join(installed)}{cluster}")


def _check_key(override: Override, base: Any) -> None:
    """``key=value`` and ``+key=value`` name a setting the composed config has (or an entry of a
    map-typed setting); anything else is a typo, refused with the closest setting named."""
    key = override.key_or_group
    parent, _, leaf = key.rpartition(".")
    parent_node = OmegaConf.select(base, parent) if parent else base
    in_map = isinstance(parent_node, DictConfig) and OmegaConf.get_type(parent_node) is dict
    if _has(base, key):
        if override.is_add():
            raise ConfigError(f"{key} is already a setting; set it without the +: {_text(override)[1:]}")
        if override.is_delete() and not in_map:
            raise ConfigError(f"{key} cannot be removed, every setting has a value; set it instead: {key}=VALUE")
        return
    if in_map:
        if override.is_add() or override.is_force_add():
            return  # a new entry of a map (e.g. robot.servo_map)
        entries = [str(k) for k in parent_node.keys()]
        raise ConfigError(f"{parent} has no entry {leaf!r}{did_you_mean(leaf, entries)}; "
                          f"its entries: {', '.join(entries) or 'none'}")
    if key.startswith("hydra.") and (override.is_add() or override.is_force_add()):
        return  # Hydra's own optional nodes (hydra.sweeper.params) take new keys; Hydra checks them
    raise ConfigError(f"unknown setting {key}{_closest_key(key, base)}; {_where_settings_are_listed(key, base)}")


def _closest_key(key: str, cfg: Any) -> str:
    """A sibling with a similar name first (gait.stpes -> gait.steps), else a similar full key."""
    parent, _, leaf = key.rpartition(".")
    node = OmegaConf.select(cfg, parent) if parent else cfg
    if isinstance(node, DictConfig) and not node._is_missing() and not node._is_none():
        names = [str(k) for k in node.keys() if parent or k != "hydra"]
        siblings = {name: f"{parent}.{name}" if parent else name for name in names}
        sibling = closest(leaf, siblings, cutoff=0.6)
        if sibling:
            return f" (did you mean {siblings[sibling]!r}?)"
    return did_you_mean(key, _setting_keys(cfg, key), cutoff=0.8)


def _has(cfg: Any, key: str) -> bool:
    node = cfg
    for part in key.split("."):
        if isinstance(node, DictConfig) and part in node:
            node = node._get_node(part)
        elif isinstance(node, ListConfig) and part.isdigit() and int(part) < len(node):
            node = node._get_node(int(part))
        else:
            return False
    return True


def _setting_keys(cfg: Any, like: str) -> list[str]:
    """Every dotted key of the config (Hydra's own only for a key that starts with hydra.)."""
    keys: list[str] = []

    def walk(node: Any, prefix: str) -> None:
        for name in node.keys():
            path = f"{prefix}{name}"
            if path == "hydra" and not like.startswith("hydra."):
                continue
            keys.append(path)
            child = node._get_node(name)
            if isinstance(child, DictConfig) and not child._is_missing() and not child._is_none():
                walk(child, path + ".")
    walk(cfg, "")
    return keys


def _where_settings_are_listed(key: str, cfg: Any) -> str:
    kind = key.split(".", 1)[0]
    if kind in KINDS and "name" in cfg.get(kind, {}):
        return f"`gaitlab {kind}={cfg[kind].name} --help` lists the settings of {kind} {cfg[kind].name}"
    if kind == "hydra":
        return "`gaitlab --cfg hydra` prints Hydra's settings"
    return "`gaitlab --help` lists the settings"


def _resolve(cfg: Any, overrides: list[str]) -> None:
    """Resolve every interpolation of the run's settings now (``${nosuch}``, ``${oc.env:UNSET}``),
    not in the middle of a run."""
    for key in cfg:
        if key == "hydra":
            continue  # Hydra's own node holds values only a running job has (hydra.job.num)
        try:
            value = cfg[key]  # a top-level value is resolved as it is read
            if OmegaConf.is_config(value):
                OmegaConf.to_container(value, resolve=True)
        except OmegaConfBaseException as exc:
            raise ConfigError(_interpolation_problem(exc, overrides)) from None


def _interpolation_problem(exc: Exception, overrides: list[str]) -> str:
    key = getattr(exc, "full_key", "") or "a setting"
    given = next((o for o in overrides if o.lstrip("+~").split("=", 1)[0] == key), key)
    env = re.search(r"Environment variable '([^']+)' not found", str(exc))
    if env:
        return (f"{given}: the environment variable {env.group(1)} is not set; set it "
                f"(export {env.group(1)}=...) or give a default: ${{oc.env:{env.group(1)},DEFAULT}}")
    missing = re.search(r"Interpolation key '([^']+)' not found", str(exc))
    if missing:
        return (f"{given}: ${{{missing.group(1)}}} names no setting; give a value, or refer to an existing "
                f"setting, e.g. ${{seed}}")
    return f"{given}: {_one_line(exc)}"


def _without_hydra(cfg: Any) -> Any:
    """The job's config as the job sees it: Hydra's own node removed."""
    task = copy.deepcopy(cfg)
    with open_dict(task):
        del task["hydra"]
    return task


def _one_line(exc: BaseException) -> str:
    """Hydra and OmegaConf errors span lines (message, full_key, object_type): keep what matters.

    Hydra's advice to append an unknown key with ``+key=`` is dropped: for a typo it is wrong.
    """
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    cause = exc.__cause__
    if cause is not None and str(cause).strip():
        lines += [line.strip() for line in str(cause).splitlines() if line.strip()]
    keep = [line for line in lines if not line.startswith(_NOISE)]
    return "; ".join(dict.fromkeys(keep)) or type(exc).__name__


_NOISE = ("object_type", "reference_type", "To append to your config use")


# ----------------------------------------------------------------------------- configs from a record


def config_from_yaml(text: str, registry: Registry, overrides: Sequence[str] = ()) -> Any:
    """A typed run config rebuilt from a record's resolved YAML, with ``overrides`` applied.

    No Hydra composition is involved, so the run is rebuilt as it was recorded even after the
    installed presets changed. ``kind=NAME`` swaps a plugin (with its default settings; the
    record's own plugin keeps its recorded settings) and ``key=value`` sets a value, checked
    against the schemas; other Hydra syntax is refused.
    The record's YAML is data: it was written resolved, so nothing in it is resolved again
    (``${oc.env:SECRET}`` stays that text), and anchors, aliases and tags are refused.
    """
    try:
        raw = OmegaConf.create(_escaped(record_yaml(text)))
    except (OmegaConfBaseException, ValueError) as exc:
        raise ConfigError(f"the record's config is not readable YAML ({_one_line(exc)})") from None
    parsed = _parse(list(overrides))
    for override in parsed:
        kind = override.key_or_group
        if kind in KINDS and override.package is None and not _names_recorded(raw, kind, override.value()):
            raw[kind] = {"name": override.value()}
    try:
        cfg = _typed(raw, registry)
        for override in parsed:
            if override.key_or_group not in KINDS:
                _set(cfg, override)
    except (OmegaConfBaseException, ValueError) as exc:
        raise ConfigError(f"the record's config does not fit the installed plugins' settings ({_one_line(exc)}); "
                          f"it was made by another version of gaitlab or of its plugins") from None
    return cfg


def _names_recorded(raw: Any, kind: str, name: Any) -> bool:
    """Whether ``kind=name`` names the plugin the record's config already has for ``kind``."""
    node = raw.get(kind)
    return isinstance(node, DictConfig) and str(node.get("name")) == str(name)


#: a record's config is a few kilobytes; anything far larger was not written by gaitlab
MAX_RECORD_YAML = 1 << 20
#: the only YAML tags a config may carry: plain data
_PLAIN_TAGS = {f"tag:yaml.org,2002:{name}" for name in ("str", "int", "float", "bool", "null", "map", "seq")}


def record_yaml(text: str) -> Any:
    """A record's config YAML as plain data: mappings, lists, strings, numbers, booleans, null.

    The events are checked before anything is built, so an alias bomb (a few hundred bytes that
    expand to gigabytes) or a ``!!python/object`` tag is refused at once, in bounded memory."""
    import yaml

    if len(text) > MAX_RECORD_YAML:
        raise ConfigError(f"the record's config is {len(text)} bytes, too large for a gaitlab config; "
                          f"the record was not written by gaitlab")
    try:
        for event in yaml.parse(text, Loader=yaml.SafeLoader):
            if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None):
                raise ConfigError("the record's config uses YAML anchors or aliases, which gaitlab never "
                                  "writes; the record was edited, so it is not read")
            tag = getattr(event, "tag", None)
            if tag and str(tag) not in _PLAIN_TAGS:
                raise ConfigError(f"the record's config has the YAML tag {tag!r}, which gaitlab never "
                                  f"writes; it is data, not code, so it is not read")
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"the record's config is not readable YAML ({_one_line(exc)})") from None


def _escaped(value: Any) -> Any:
    """Strings with ``${`` kept as text: OmegaConf would otherwise resolve them as interpolations."""
    if isinstance(value, str):
        return value.replace("${", "\\${")
    if isinstance(value, dict):
        return {str(k): _escaped(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_escaped(v) for v in value]
    return value


def replayed(cfg: Any, registry: Registry, overrides: list[str]) -> Any:
    """The config of a run on a robot that replays a record: the record's own config with the
    command line's ``overrides`` on top (so ``robot=replay robot.log=RUN/trials.mcap`` alone
    reproduces the run); ``cfg`` unchanged for every other robot."""
    from gaitlab.recording import read_record

    info = registry.get("robot", cfg.robot.name)
    log = info.cls.replays(OmegaConf.to_object(cfg.robot))
    if not log:
        return cfg
    text = read_record(log).config_yaml
    if not text:
        return cfg
    return config_from_yaml(text, registry, [o for o in overrides if not o.startswith("hydra")])


def replay_choices(overrides: Sequence[str], registry: Registry) -> list[str]:
    """``kind=NAME`` for each plugin of the record a replaying robot answers from that the command
    line does not choose (the gait, optimiser and fitness; ``[]`` when no robot replays).

    A replay takes its settings from the log, so ``robot=replay robot.log=RUN/trials.mcap
    optimiser.repertoire=MAP`` sets a setting of the log's optimiser (ite), not of the default
    one (bayes): the overrides are checked and composed with the log's plugins. A log that does
    not read gives none: the replay robot says why, in its own line, when it is built."""
    from gaitlab.recording import read_record

    parsed = _parse(list(overrides))
    chosen = {o.key_or_group for o in parsed if o.key_or_group in KINDS and o.package is None}
    robots = [o for o in parsed if o.key_or_group == "robot" and o.package is None]
    if not robots or robots[-1].is_sweep_override() or robots[-1].is_delete():
        return []
    try:
        info = registry.get("robot", str(robots[-1].value()))
    except GaitlabError:
        return []   # the composition's own check names it
    given = {o.key_or_group[len("robot."):]: o.value() for o in parsed
             if o.key_or_group.startswith("robot.") and o.type.name == "CHANGE" and not o.is_sweep_override()}
    try:
        config = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(info.cls.Config), given))
        log = info.cls.replays(config)
        raw = record_yaml(read_record(log).config_yaml) if log else None
    except (GaitlabError, OmegaConfBaseException, ValueError, TypeError, OSError):
        return []
    if not isinstance(raw, dict):
        return []
    choices = []
    for kind in KINDS:
        node = raw.get(kind)
        if kind != "robot" and kind not in chosen and isinstance(node, dict) and isinstance(node.get("name"), str):
            choices.append(f"{kind}={node['name']}")
    return choices


def _typed(raw: Any, registry: Registry) -> Any:
    cfg = OmegaConf.structured(RunConfig)
    for kind in KINDS:
        node = raw.get(kind)
        if not isinstance(node, DictConfig) or "name" not in node:
            raise ConfigError(f"the record's config names no {kind}; it was not written by a gaitlab run")
        info = registry.get(kind, str(node.name))
        cfg[kind] = OmegaConf.merge(OmegaConf.structured(schema_of(info.cls, info.name)), node)
    # masked_copy keeps the nodes (and so their escapes); raw[key] would hand back unescaped text
    return OmegaConf.merge(cfg, OmegaConf.masked_copy(raw, [key for key in raw if key not in KINDS]))


def _set(cfg: Any, override: Override) -> None:
    if override.type.name != "CHANGE" or override.is_sweep_override():
        raise ConfigError(f"'{override.input_line}' is not a plain key=value override; only those apply here")
    key = override.key_or_group
    if OmegaConf.select(cfg, key, default=_MISSING_KEY) is _MISSING_KEY:
        raise ConfigError(f"{key} is not a setting of this run; `gaitlab <kind>=<name> --cfg job` lists them")
    try:
        OmegaConf.update(cfg, key, override.value(), merge=True)
    except (OmegaConfBaseException, ValueError) as exc:   # the override's fault, not the record's
        line = _one_line(exc)
        full_key = re.search(r"full_key: (\S+)", line)
        value = (override.input_line or "").partition("=")[2]
        chosen = [f"{kind}={cfg[kind].name}" for kind in KINDS if "name" in cfg.get(kind, {})]   # the record's plugins
        raise ConfigError(_type_mismatch(key, value, line, full_key.group(1) if full_key else key, chosen)
                          or f"{override.input_line}: {line}") from None


_MISSING_KEY = object()


# ----------------------------------------------------------------------------- run folders

#: the sweeper whose jobs are known before any runs (one per combination of the swept values)
BASIC_SWEEPER = "hydra._internal.core_plugins.basic_sweeper.BasicSweeper"


def check_run_folder(cfg: Any) -> None:
    """Refuse, before Hydra writes anything, a run folder that cannot be written or already holds
    a run (its record or its ``.hydra/`` config): nothing recorded is ever overwritten.

    ``cfg`` is the config Hydra runs the job with; the folder is resolved from it here, and
    Hydra's ``now`` resolver keeps that value, so the folder checked is the folder written.
    """
    folder = Path(str(cfg.hydra.run.dir))
    given = f"hydra.run.dir={folder}"
    _check_folder(folder, given, "hydra.run.dir")
    _check_unused(folder, str(cfg.record), cfg.hydra.output_subdir, given, "hydra.run.dir")
    _check_writable(folder, given, "hydra.run.dir")


def check_sweep_folders(cfg: Any) -> None:
    """Like :func:`check_run_folder` for a sweep: its folder, and every job's folder in it."""
    sweep = Path(str(cfg.hydra.sweep.dir))
    given = f"hydra.sweep.dir={sweep}"
    _check_folder(sweep, given, "hydra.sweep.dir")
    if (sweep / SWEEP_CONFIG).exists():
        raise ConfigError(f"{given} already holds a sweep ({sweep / SWEEP_CONFIG}); choose a new "
                          f"hydra.sweep.dir so its config and records are not overwritten")
    taken: dict[str, int] = {}
    # every job's folder, the sweep's folder new or not: hydra.sweep.subdir may lead out of it
    for num, job in enumerate(_sweep_jobs(cfg)):
        # as the OS will resolve it once Hydra has made the sweep's folder (sweep/../run is run)
        folder = Path(os.path.normpath(os.path.join(str(job.hydra.sweep.dir), str(job.hydra.sweep.subdir))))
        where = f"{given}: job {num}'s folder {folder}"
        same = taken.setdefault(os.path.abspath(folder), num)
        if same != num:
            raise ConfigError(f"{given}: jobs {same} and {num} would both write into {folder}; give each job a "
                              f"folder of its own, e.g. hydra.sweep.subdir='${{hydra.job.num}}' (the default)")
        _check_folder(folder, where, "hydra.sweep.dir")
        _check_unused(folder, str(job.record), job.hydra.output_subdir, where, "hydra.sweep.dir")
    _check_writable(sweep, given, "hydra.sweep.dir")


def _sweep_jobs(cfg: Any) -> list[Any]:
    """Each job's config, made as the basic sweeper and launchers make them (other sweepers
    choose their jobs while they run, so they are not known here)."""
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper

    if cfg.hydra.sweeper.get("_target_") != BASIC_SWEEPER:
        return []
    loader = GlobalHydra.instance().config_loader()
    params = [f"{key}={value}" for key, value in (cfg.hydra.sweeper.get("params") or {}).items()]
    arguments = params + [str(override) for override in cfg.hydra.overrides.task]
    parsed = OverridesParser.create(config_loader=loader).parse_overrides(arguments)
    jobs = []
    for num, overrides in enumerate(o for batch in BasicSweeper.split_arguments(parsed, None) for o in batch):
        job = loader.load_sweep_config(cfg, list(overrides))
        with open_dict(job):
            job.hydra.job.num = job.hydra.job.id = num
        jobs.append(job)
    return jobs


def _nearest_existing(folder: Path) -> Path:
    """The folder itself if it exists, else the nearest of its parents that does."""
    existing = folder
    while not os.path.exists(existing) and existing.parent != existing:
        existing = existing.parent
    return existing


def _check_folder(folder: Path, given: str, key: str) -> None:
    """The folder, or the nearest of its parents that exists, is a folder (not a file)."""
    existing = _nearest_existing(folder)
    if os.path.exists(existing) and not existing.is_dir():
        where = "is a file" if existing == folder else f"is inside {existing}, which is a file"
        raise ConfigError(f"{given} {where}, not a folder; give the run a folder of its own, "
                          f"e.g. {key}=outputs/NAME")


def _check_unused(folder: Path, record: str, output_subdir: str | None, given: str, key: str) -> None:
    record_path = folder / record
    if os.path.lexists(record_path):
        resume = f"continue it with `gaitlab resume {folder}`, or " if key == "hydra.run.dir" else ""
        raise ConfigError(f"{given} already holds a run (its record {record_path}); {resume}choose a new "
                          f"folder ({key}=...) so no recorded trial is overwritten")
    if output_subdir is not None and os.path.lexists(folder / str(output_subdir)):
        busy = holder(folder)
        if busy is not None:   # a run that has not recorded its first trial yet (connecting, settling)
            raise ConfigError(f"{given} is in use by {busy}; wait for it to finish or stop it first, or choose a "
                              f"new folder ({key}=...)")
        if os.path.lexists(folder / saved_record_name(folder)):
            raise ConfigError(f"{given} already holds a run's config ({folder / str(output_subdir)}); choose a "
                              f"new folder ({key}=...) so it is not overwritten")
        # else the config of a run stopped before it recorded anything: nothing to lose, so the
        # same command may start again here (Hydra writes the config afresh)


def _check_writable(folder: Path, given: str, key: str) -> None:
    """A folder can be made (and written) where the run folder goes: tried, not guessed from
    permission bits, which say nothing of read-only disks, /proc, or what root may do."""
    existing = _nearest_existing(folder)
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".gaitlab-", dir=existing))
    except OSError as exc:
        raise ConfigError(f"{given}: cannot write in {existing} ({exc.strerror or exc}); choose a folder "
                          f"you can write to, e.g. {key}=outputs/NAME") from None


class Refused(BaseException):
    """A :class:`GaitlabError` raised inside Hydra, carried out of it for the CLI to report.

    A BaseException, because Hydra reports every Exception of a job its own way (a traceback)."""

    def __init__(self, error: GaitlabError):
        super().__init__(str(error))
        self.error = error


class RunFolderGuard(Callback):
    """The Hydra callback (``hydra.callbacks`` in conf/config.yaml) that checks the run's folder,
    or the sweep's and its jobs' folders, after Hydra composed the config and before it writes."""

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        _carry(check_run_folder, config)

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        _carry(check_sweep_folders, config)
        _check_sweep_config_writable(config)

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        """Say where the sweep is and the command that reports on it."""
        from gaitlab.console import say

        folder = config.hydra.sweep.dir
        say(f"gaitlab: the sweep's records are in {folder}; `gaitlab report {folder}` draws the optimiser x gait "
            f"grid and judges every job's recommendation")


def _carry(check: Any, config: DictConfig) -> None:
    try:
        check(config)
    except GaitlabError as exc:
        raise Refused(exc) from None



def _check_sweep_config_writable(config: DictConfig) -> None:
    """Write the sweep's ``multirun.yaml`` as the sweeper is about to, so a full disk is one line
    here rather than a traceback from inside the sweeper; a failed write leaves no file behind
    (a sweep folder holding one is refused as taken)."""
    path = Path(str(config.hydra.sweep.dir)) / SWEEP_CONFIG
    made = not path.parent.exists()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        OmegaConf.save(config, path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            path.unlink()
            if made:
                path.parent.rmdir()
        raise Refused(_unwritten_config("sweep's", path.parent, exc)) from None


def _unwritten_config(whose: str, folder: Path, exc: OSError) -> RecordError:
    why = "its disk is full" if exc.errno == errno.ENOSPC else (exc.strerror or str(exc))
    return RecordError(f"cannot write the {whose} config in {folder} ({why}); free some space (or fix the "
                       f"folder), then run the same command again: nothing was recorded")


@contextlib.contextmanager
def config_writes_refused() -> Iterator[None]:
    """While Hydra runs: a run's ``.hydra/`` config that cannot be written (a full disk) is one
    line, exit 2, not Hydra's traceback, and takes the files already written along, so the same
    command can use the folder once there is room.

    Hydra writes those files in ``hydra.core.utils._save_config`` before any callback or job code
    runs, so that function is wrapped for the while (hydra-core is pinned below 1.4, where it is
    still there; without it the wrap is skipped)."""
    from hydra.core import utils

    save = getattr(utils, "_save_config", None)
    if save is None:
        yield
        return

    def saved(cfg: Any, filename: str, output_dir: Path) -> None:
        try:
            save(cfg, filename, output_dir)
        except OSError as exc:
            # the folder check refused any folder that held a .hydra/: this one is this job's own
            shutil.rmtree(output_dir, ignore_errors=True)
            raise Refused(_unwritten_config("run's", Path(output_dir).parent, exc)) from None

    utils._save_config = saved
    try:
        yield
    finally:
        utils._save_config = save


# ----------------------------------------------------------------------------- launchers

#: the launcher that runs a sweep's jobs one after another in this process
SEQUENTIAL_LAUNCHER = "hydra._internal.core_plugins.basic_launcher.BasicLauncher"
#: the launcher that submits a sweep's jobs to SLURM (hydra-submitit-launcher)
SLURM_LAUNCHER = "hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher"


def _check_launcher(cfg: Any, registry: Registry) -> None:
    """Refuse, before any job, a launcher that cannot run this sweep here: SLURM's without SLURM,
    or a parallel one for a robot that cannot be shared (one port, one robot).

    A robot class declares ``exclusive = True`` when two jobs cannot share it (the serial robot does).
    """
    launcher = cfg.hydra.launcher
    if launcher.get("_target_") == SLURM_LAUNCHER and shutil.which("srun") is None:
        # submitit finds SLURM by its srun command and raises deep inside the launch otherwise
        raise ConfigError("hydra/launcher=submitit_slurm submits the jobs to SLURM, but this machine has no "
                          "SLURM (no srun on PATH); run the sweep on the cluster's login node, where sbatch and "
                          "srun are, with gaitlab installed there (pip install 'gaitlab[cluster]'), or here with "
                          "hydra/launcher=joblib or submitit_local")
    info = registry.get("robot", cfg.robot.name)
    if info.cls.exclusive and _parallel(launcher):
        raise ConfigError(f"robot={info.name} cannot run in parallel (one port, one robot), but "
                          f"hydra/launcher runs jobs side by side; drop hydra/launcher=... so the "
                          f"sweep's jobs run one after another")


def _parallel(launcher: Any) -> bool:
    if launcher.get("_target_") == SEQUENTIAL_LAUNCHER:
        return False
    return bool(launcher.get("n_jobs", None) != 1)


# ----------------------------------------------------------------------------- the plan of a run


@dataclass(frozen=True)
class Choice:
    """A plugin chosen by a config: the registered class and its checked settings."""

    info: PluginInfo
    config: Any

    @property
    def label(self) -> str:
        """How reasons name it: ``gait 'wave' (gaitlab-wave 0.2)``."""
        return f"{self.info.kind} {self.info.name!r} ({self.info.distribution} {self.info.version})"


@dataclass
class RunPlan:
    """A composed config turned into plugin choices and run settings, all checked."""

    choices: dict[str, Choice]
    protocol: Protocol
    budget: int
    seed: int
    record: str
    live: bool
    config_yaml: str
    settings: RunConfig = dataclasses.field(default_factory=RunConfig)
    priors: tuple[Any, ...] = ()   # gaitlab.priors.PriorRun: the earlier runs this one warm-starts from


def plan(cfg: DictConfig, registry: Registry, recorded_priors: tuple[Any, ...] | None = None) -> RunPlan:
    """Check a composed config: every plugin exists and every value is in range; read the prior
    runs it names (or take ``recorded_priors``, the ones a record kept) and check their gait."""
    from gaitlab import priors

    choices = {kind: _choose(kind, cfg[kind], registry) for kind in KINDS}
    run = _run_config(cfg)
    check_run_config(run)
    if run.prior and recorded_priors is None:
        run.prior = priors.absolute(run.prior)
        cfg = copy.deepcopy(cfg)
        cfg.prior = run.prior   # the record names the runs from anywhere
    cfg = _absolute_paths(cfg, choices)
    cfg = _pinned_settings(cfg, choices)
    protocol = Protocol(**dataclasses.asdict(run.protocol))
    loaded = recorded_priors if recorded_priors is not None else \
        priors.load(run.prior, choices, registry, lambda text: config_from_yaml(text, registry), run.protocol)
    return RunPlan(choices, protocol, run.budget, run.seed, run.record, run.live,
                   OmegaConf.to_yaml(cfg, resolve=True), run, loaded)


def _absolute_paths(cfg: DictConfig, choices: dict[str, Choice]) -> DictConfig:
    """Each plugin setting declared ``path=True`` that names an existing file or folder, made
    absolute in the plugin's config and in the config the record keeps (``optimiser.repertoire``,
    ``robot.log``): a resume or report from another folder finds it."""
    def absolute(choice: Choice) -> dict[str, Any]:
        made = {}
        for f in dataclasses.fields(choice.config):
            value = getattr(choice.config, f.name)
            words = f.metadata.get("path")
            if not (words and isinstance(value, str) and value and os.path.exists(value)):
                continue
            if isinstance(words, tuple) and value in words:   # e.g. robot.limits_file=off: a word, not a file
                continue
            if (resolved := str(Path(value).expanduser().resolve())) != value:
                made[f.name] = resolved
        return made

    return _set_on_plugins(cfg, choices, absolute)


def _pinned_settings(cfg: DictConfig, choices: dict[str, Choice]) -> DictConfig:
    """Each plugin's ``pinned()`` settings, set in its config and in the config the record keeps."""
    return _set_on_plugins(cfg, choices, lambda choice: choice.info.cls.pinned(choice.config))


def _set_on_plugins(cfg: DictConfig, choices: dict[str, Choice],
                    settings_of: Callable[[Choice], dict[str, Any]]) -> DictConfig:
    """``settings_of(choice)`` set on each plugin's config and in the config the record keeps (a
    copy of ``cfg``, made only when something is set: the caller's stays as it was)."""
    copied = False
    for kind, choice in choices.items():
        for key, value in settings_of(choice).items():
            cfg = cfg if copied else copy.deepcopy(cfg)
            copied = True
            setattr(choice.config, key, value)
            cfg[kind][key] = value
    return cfg


def _run_config(cfg: DictConfig) -> RunConfig:
    run = OmegaConf.to_object(cfg)
    if not isinstance(run, RunConfig):
        raise ConfigError(f"the config is not a gaitlab run config; compose it from {CONFIG_MODULE}")
    return run


def _choose(kind: str, node: Any, registry: Registry) -> Choice:
    if not isinstance(node, DictConfig) or "name" not in node:
        raise ConfigError(f"no {kind} chosen; add {kind}=NAME (`gaitlab plugins` lists them)")
    info = registry.get(kind, node.name)
    config = OmegaConf.to_object(node)
    if not isinstance(config, info.cls.Config):
        raise ConfigError(f"{kind}={node.name} has no typed settings; its plugin's Config was not registered")
    check_config(config, kind)
    return Choice(info, config)
