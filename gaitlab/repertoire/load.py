"""A finished (or cut-off) map read back: what ``optimiser=ite`` and the benchmarks use."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gaitlab.errors import ConfigError, RecordedSettingError, RecordError
from gaitlab.recording.maps import MAP_RECORD, BatchMessage, EliteMessage, MapRecord, read_map
from gaitlab.repertoire.build import Grid, MapElites, find_map


@dataclass
class Repertoire:
    """A behaviour-performance map: one row per elite.

    ``descriptors`` (n x b) in the units of ``descriptor_names``; ``policies`` (n x d) in the unit
    cube of the gait ``gait`` with settings ``gait_config`` and parameters ``parameters``;
    ``fitness`` (n,) the mean over the map's worlds, ``worlds`` (n x K) each world's value;
    ``ranges`` and ``cells`` the grid; ``robot`` the simulator it was built on; ``protocol`` the
    trial protocol its evaluations ran (empty when its record does not say).
    """

    path: Path
    descriptors: np.ndarray
    policies: np.ndarray
    fitness: np.ndarray
    worlds: np.ndarray
    cells: np.ndarray
    gait: str
    gait_config: dict[str, Any]
    parameters: list[dict[str, Any]]
    robot: str
    fitness_name: str
    descriptor_names: tuple[str, ...]
    ranges: tuple[tuple[float, float], ...]
    grid: tuple[int, ...]
    evaluations: int
    finished: bool
    facts: dict[str, Any] = field(default_factory=dict)
    protocol: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.fitness)

    def normalised_descriptors(self) -> np.ndarray:
        """The descriptors mapped onto [0, 1] by the grid's ranges (what the map's cells tile)."""
        low = np.array([r[0] for r in self.ranges])
        high = np.array([r[1] for r in self.ranges])
        scaled: np.ndarray = np.clip((self.descriptors - low) / (high - low), 0.0, 1.0)
        return scaled


def load(path: str | Path, batches: int = 0) -> Repertoire:
    """The map in ``path`` (a ``gaitlab repertoire`` run folder or its ``repertoire.mcap``).

    A finished map is read from its elites; one cut off by a kill is the archive its recorded
    batches fill (a resume goes on from the same archive). ``batches=N``: the archive of its
    first N batches, as the map was when it held N (finished or not since)."""
    record = read_map(_found(path))
    used = record.whole_batches
    if batches:
        used = _first_batches(record, batches)
        elites = _rebuilt_elites(record, used)
    elif record.elites_whole:
        elites, used = record.elites, record.batches
    else:   # cut off by a kill, or its elites damaged: the archive its whole batches fill
        elites = _rebuilt_elites(record, used) if used and record.facts("repertoire") else []
    if not elites and record.damage:
        raise RecordError(f"{record.path} is damaged and no elite or batch of it reads "
                          f"({'; '.join(record.damage)}); build the map again with `gaitlab repertoire`")
    if not elites:
        raise RecordError(f"{record.path} holds no elite yet; let `gaitlab repertoire` evaluate at least one "
                          f"batch (or `gaitlab resume {record.path.parent}` finish it)")
    return _repertoire(record, elites, len(used), finished=record.elites_whole and len(used) == len(record.batches))


def _found(path: str | Path) -> Path:
    """The map's record; a run resumed or replayed from a map that has moved says where to give it."""
    try:
        return find_map(path)
    except ConfigError as exc:
        raise RecordedSettingError(str(exc), recorded=f"{path} holds no map ({MAP_RECORD}) any more: the map the "
                                                      f"run adapted from has moved or gone; give its new place "
                                                      f"(optimiser.repertoire=PATH)") from None


def whole_batches(path: str | Path) -> int:
    """How many batches of the map in ``path`` a cut-off map's archive holds now (0 for a
    finished map, whose elites never change): what a run adapting from it pins."""
    record = read_map(find_map(path))
    return 0 if record.elites_whole else len(record.whole_batches)


def _first_batches(record: MapRecord, count: int) -> list[BatchMessage]:
    whole = record.whole_batches
    if len(whole) < count:
        raise RecordedSettingError(
            f"{record.path} holds only {len(whole)} whole batches, not the first {count} that "
            f"optimiser.batches={count} adapts from; give optimiser.batches={len(whole)} or less (0 for all of them)",
            recorded=f"{record.path} holds {len(whole)} whole batches, but the run adapted from its first {count} "
                     f"(optimiser.batches={count}): the map was replaced or damaged since; give the map the run "
                     f"adapted from (optimiser.repertoire=PATH)")
    return whole[:count]


def _rebuilt_elites(record: MapRecord, batches: list[BatchMessage]) -> list[EliteMessage]:
    facts = record.facts("repertoire")
    grid = Grid(tuple(facts["descriptors"]), tuple(tuple(r) for r in facts["ranges"]), tuple(facts["cells"]))
    settings = _settings(record)
    dimension = int(record.facts("gait")["dimension"])
    elites = MapElites(dimension, grid, settings, int(record.facts("gaitlab")["seed"]))
    for batch in batches:  # added in the order they were told: the same archive
        elites.add(batch)
    return elites.elites()


def _settings(record: MapRecord) -> Any:
    from gaitlab.composition import record_yaml
    from gaitlab.settings import RepertoireConfig

    raw = record_yaml(record.config_yaml).get("repertoire", {})
    known = {k: v for k, v in raw.items() if k in RepertoireConfig.__dataclass_fields__}
    return RepertoireConfig(**known)


def _repertoire(record: MapRecord, elites: list[EliteMessage], batches: int, finished: bool) -> Repertoire:
    facts, gait = record.facts("repertoire"), record.facts("gait")
    config = _config(record)
    return Repertoire(
        path=record.path, descriptors=np.array([e.descriptors for e in elites], dtype=float),
        policies=np.array([e.policy for e in elites], dtype=float), fitness=np.array([e.fitness for e in elites]),
        worlds=np.array([e.worlds for e in elites], dtype=float), cells=np.array([e.cell for e in elites], dtype=int),
        gait=str(gait["name"]), gait_config=config.get("gait", {}), parameters=list(gait["parameters"]),
        robot=str(record.facts("robot")["name"]), fitness_name=str(config.get("fitness", {}).get("name", "")),
        descriptor_names=tuple(facts["descriptors"]), ranges=tuple(tuple(r) for r in facts["ranges"]),
        grid=tuple(facts["cells"]), evaluations=batches * int(facts["batch"]),
        finished=finished, facts=facts, protocol=dict(record.facts("gaitlab").get("protocol") or {}))


def _config(record: MapRecord) -> dict[str, Any]:
    from gaitlab.composition import record_yaml

    loaded = record_yaml(record.config_yaml)
    return loaded if isinstance(loaded, dict) else {}
