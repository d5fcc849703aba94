"""Warm starts from earlier runs: ``gaitlab prior=RUN[,RUN...]``.

A prior is the record of an earlier run of the same gait (same gait plugin, same settings, same
parameters); anything else is a one-line :class:`~gaitlab.errors.ConfigError` naming both gaits.
What the earlier run told its optimiser becomes, for the new one,

* **observations** when the earlier run measured the same thing: the same robot plugin with the
  same settings that decide what a trial measures (:meth:`gaitlab.Robot.world_settings`: a
  serial robot's port or time-outs do not count, a simulator's ground or damage does), the
  same fitness with the same settings, and the same trial protocol;
* **prior knowledge** otherwise (another robot, another simulator, another world or fitness):
  the values are in other units and of another function, so they only shape where to look.

Each optimiser decides what to do with either (:meth:`gaitlab.Optimiser.warm_start`). The
observations are read once, when the run is planned, and kept in the new record's ``prior``
metadata, so ``gaitlab resume`` warm-starts from exactly what the run started from even when the
earlier records have moved or grown since.
"""

from __future__ import annotations

import dataclasses
import json
import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import OmegaConf

from gaitlab.contracts import Protocol
from gaitlab.errors import ConfigError, GaitlabError, PluginError, RecordError

#: the record's metadata record that keeps the prior runs
PRIOR_METADATA = "prior"
LOG = logging.getLogger("gaitlab")
#: a record's resolved config YAML -> the typed run config it describes
ReadConfig = Callable[[str], Any]


@dataclass(frozen=True)
class PriorRun:
    """One earlier run as a warm start: as ``prior=`` named it, the record read, what it was told."""

    given: str
    path: str
    robot: str
    same_robot: bool
    policies: tuple[tuple[float, ...], ...]
    values: tuple[float, ...]

    def observations(self) -> list[tuple[np.ndarray, float]]:
        """Its told trials as (policy, value) pairs, in the order they were told."""
        return [(np.array(p, dtype=float), float(v)) for p, v in zip(self.policies, self.values)]

    def as_json(self) -> dict[str, Any]:
        return {"given": self.given, "path": self.path, "robot": self.robot, "same_robot": self.same_robot,
                "policies": [list(p) for p in self.policies], "values": list(self.values)}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> PriorRun:
        return cls(str(data["given"]), str(data["path"]), str(data["robot"]), bool(data["same_robot"]),
                   tuple(tuple(float(x) for x in p) for p in data["policies"]),
                   tuple(float(v) for v in data["values"]))


# ----------------------------------------------------------------------------- the setting


def paths(setting: str) -> list[str]:
    """The runs a ``prior`` setting names (comma-separated, blanks ignored)."""
    return [part.strip() for part in setting.split(",") if part.strip()]


def absolute(setting: str) -> str:
    """The setting with every run as an absolute path, so the record names them from anywhere."""
    return ",".join(str(Path(p).expanduser().resolve()) for p in paths(setting))


# ----------------------------------------------------------------------------- reading the runs


def load(setting: str, choices: dict[str, Any], registry: Any, read_config: ReadConfig,
         protocol: Any) -> tuple[PriorRun, ...]:
    """Read every run the setting names and check it against this run's plugin ``choices`` and
    trial ``protocol``; ``read_config`` rebuilds a record's config (composition's
    ``config_from_yaml``, which calls this)."""
    return tuple(_load_one(path, choices, registry, read_config, protocol) for path in paths(setting))


def _load_one(given: str, choices: dict[str, Any], registry: Any, read_config: ReadConfig,
              protocol: Any) -> PriorRun:
    from gaitlab.recording import read_record
    from gaitlab.runfolder import find_record

    try:
        path = find_record(given)
    except GaitlabError as exc:
        raise type(exc)(f"prior={given}: {exc}") from None
    record = read_record(path)
    if not record.config_yaml:
        raise RecordError(f"prior={given}: {path} holds no gaitlab config; give the folder of a gaitlab run")
    try:
        theirs = read_config(record.config_yaml)
    except GaitlabError as exc:
        raise ConfigError(f"prior={given}: {exc}") from None
    _check_gait(given, theirs.gait, choices["gait"], record.metadata.get("gait", {}))
    told = [(e.event.policy, e.event.told) for e in record.trials if e.event.told is not None]
    if not told:
        raise RecordError(f"prior={given}: {path} has no trial its optimiser was told (a `gaitlab play` record, "
                          f"or a run stopped before its first trial); give a run with told trials")
    same = _same_world(theirs, choices, registry, read_config) and \
        not Protocol.differences(_settings(protocol), _settings(theirs.protocol))   # the same trials: what a fitness sums
    return PriorRun(given, str(path.resolve()), _robot_label(theirs.robot), same,
                    tuple(tuple(float(x) for x in p) for p, _ in told), tuple(float(v) for _, v in told if v is not None))


def _settings(node: Any) -> dict[str, Any]:
    """A plugin node or Config dataclass as plain data, its ``name`` included."""
    data = dataclasses.asdict(node) if dataclasses.is_dataclass(node) and not isinstance(node, type) \
        else OmegaConf.to_container(node, resolve=True)
    plain: dict[str, Any] = json.loads(json.dumps(data, default=str))
    return plain


def _check_gait(given: str, theirs: Any, ours: Any, recorded: dict[str, str]) -> None:
    mine = {"name": ours.info.name, **_settings(ours.config)}
    other = _settings(theirs)
    differ = ["name"] if mine["name"] != other.get("name") else \
        sorted(k for k in set(mine) | set(other) if mine.get(k) != other.get(k))
    if differ:
        raise ConfigError(f"prior={given} is a run of gait {_gait_label(other, differ)}, but this run's gait is "
                          f"{_gait_label(mine, differ)}; give prior runs of the same gait and settings")
    parameters = recorded.get("parameters")
    if parameters:
        mine_params = [dataclasses.asdict(p) for p in ours.info.cls(ours.config).parameters]
        if json.loads(parameters) != json.loads(json.dumps(mine_params)):
            raise ConfigError(f"prior={given} was recorded with other parameters of gait {ours.info.name!r} "
                              f"(another version of its plugin); give prior runs of the same gait version")


def _gait_label(settings: dict[str, Any], keys: list[str]) -> str:
    shown = ", ".join(f"{k}={settings.get(k)}" for k in keys if k != "name")
    return repr(settings.get("name")) + (f" ({shown})" if shown else "")


def _same_world(theirs: Any, choices: dict[str, Any], registry: Any, read_config: ReadConfig) -> bool:
    """Whether the earlier run's told values are observations of this run's fitness on this robot."""
    fitness = choices["fitness"]
    if _settings(theirs.fitness) != {"name": fitness.info.name, **_settings(fitness.config)}:
        return False
    robot = choices["robot"]
    ours = OmegaConf.create({"name": robot.info.name, **_settings(robot.config)})
    return _world(theirs.robot, registry, read_config) == _world(ours, registry, read_config)


def _world(node: Any, registry: Any, read_config: ReadConfig) -> tuple[str, Any]:
    """A robot node's plugin name and the settings that decide what its trials measure; for a
    robot that replays a record, those of the robot that made the record."""
    from gaitlab.recording import read_record

    info = registry.get("robot", str(node.name))
    config = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(info.cls.Config), _without_name(node)))
    log = info.cls.replays(config)
    text = ""
    if log and Path(log).is_file():   # a log named relative to another folder: the replay counts as itself
        text = read_record(log).config_yaml
    if text:
        return _world(read_config(text).robot, registry, read_config)
    return info.name, _plain(info.cls.world_settings(config))


def _without_name(node: Any) -> Any:
    data = _settings(node)
    data.pop("name", None)
    return data


def _plain(data: dict[str, Any]) -> Any:
    return json.loads(json.dumps(data, default=str, sort_keys=True))


def _robot_label(node: Any) -> str:
    return str(node.name)


# ----------------------------------------------------------------------------- the record


def metadata(priors: Sequence[PriorRun]) -> dict[str, str]:
    """The ``prior`` metadata record: the runs and every observation the warm start used."""
    return {"runs": json.dumps([p.as_json() for p in priors]), "count": str(len(priors))}


def from_metadata(recorded: dict[str, str], setting: str) -> tuple[PriorRun, ...] | None:
    """The prior runs a record started from, if it kept them for this ``setting`` (None: read the files)."""
    if not recorded or not setting:
        return None
    runs = tuple(PriorRun.from_json(r) for r in json.loads(recorded.get("runs", "[]")))
    return runs if [r.given for r in runs] == paths(setting) else None


# ----------------------------------------------------------------------------- the warm start


def warm_start(optimiser: Any, priors: Sequence[PriorRun], label: str) -> None:
    """Hand the optimiser the prior knowledge first, then the observations (before its first ask)."""
    for same in (False, True):
        observations = [o for p in priors if p.same_robot is same for o in p.observations()]
        if not observations:
            continue
        try:
            optimiser.warm_start(observations, same_robot=same)
        except GaitlabError:
            raise
        except Exception as exc:
            raise PluginError(f"{label} raised in warm_start(): {type(exc).__name__}: {exc}; "
                              f"run without prior= or fix the optimiser") from None
    for prior in priors:
        kind = "observations" if prior.same_robot else f"prior knowledge (robot {prior.robot!r}, its world, the fitness or the trial protocol differ)"
        LOG.info("prior %s: %d trials as %s", prior.path, len(prior.values), kind)
