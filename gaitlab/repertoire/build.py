"""Building the map: MAP-Elites (pyribs) over the gait's unit cube, batch by batch, recorded.

The archive is a pyribs ``GridArchive`` over the two wheel descriptors
(:mod:`~gaitlab.repertoire.descriptors`), ``repertoire.cells`` cells spanning
``repertoire.speed_range`` x ``repertoire.turn_range``. ``repertoire.emitter`` chooses what
proposes each batch: one ``IsoLineEmitter`` (the Iso+LineDD mutation of Vassiliades and Mouret: a
small isotropic step plus a step along the line to another elite) from uniform random policies,
or CMA-ME's CMA-ES emitters; a ``Scheduler`` asks and tells. Each batch is scored by the pool (:mod:`~gaitlab.repertoire.workers`) and written
to the record before it is told, so a kill loses at most the batch in flight.

A resume rebuilds the same MAP-Elites from the record: a fresh scheduler with the same seed is
told each recorded batch after checking that it asks for the same policies, then goes on.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import platform
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

import gaitlab
from gaitlab import console
from gaitlab.composition import RunPlan
from gaitlab.errors import ConfigError, RecordError
from gaitlab.recording.maps import DONE_METADATA, MAP_RECORD, BatchMessage, EliteMessage, MapRecord, MapRecorder, read_map
from gaitlab.recording.writer import keep_damaged_original, sync_folder
from gaitlab.repertoire.descriptors import FEET_NAMES, NAMES
from gaitlab.repertoire.evaluate import Spec
from gaitlab.repertoire.workers import Pool, pool_for
from gaitlab.settings import RepertoireConfig

if TYPE_CHECKING:   # pyribs loads its numba kernels on import (seconds): only when a map is built
    from ribs.archives import ArchiveBase
    from ribs.emitters import EmitterBase

#: a resumed ask may differ from the recorded policy by float noise only
POLICY_TOLERANCE = 1e-9

Say = Callable[[str], None]


@dataclass(frozen=True)
class Grid:
    """The map's grid: the descriptors' names, the range each spans and its number of cells."""

    names: tuple[str, ...]
    ranges: tuple[tuple[float, float], ...]
    cells: tuple[int, ...]

    @classmethod
    def of(cls, config: RepertoireConfig) -> Grid:
        """The grid the settings ask for; ConfigError naming the setting when it cannot be one."""
        if config.descriptors == "feet":
            if len(config.feet_cells) != len(FEET_NAMES):
                raise ConfigError(f"repertoire.feet_cells={list(config.feet_cells)} needs {len(FEET_NAMES)} counts, "
                                  f"one per descriptor ({', '.join(FEET_NAMES)}), e.g. repertoire.feet_cells=[8,8,8]")
            return cls(FEET_NAMES, ((0.0, 1.0),) * len(FEET_NAMES), tuple(int(c) for c in config.feet_cells))
        if len(config.cells) != len(NAMES):
            raise ConfigError(f"repertoire.cells={list(config.cells)} needs {len(NAMES)} counts, one per descriptor "
                              f"({', '.join(NAMES)}), e.g. repertoire.cells=[20,20]")
        ranges = []
        for key, span in (("speed_range", config.speed_range), ("turn_range", config.turn_range)):
            if len(span) != 2 or not span[0] < span[1]:
                raise ConfigError(f"repertoire.{key}={list(span)} is not a range; give [LOW,HIGH] with LOW < HIGH")
            ranges.append((float(span[0]), float(span[1])))
        return cls(NAMES, tuple(ranges), tuple(int(c) for c in config.cells))


# ----------------------------------------------------------------------------- MAP-Elites


class MapElites:
    """pyribs' archive, emitter and scheduler for a gait of ``dimension`` parameters."""

    def __init__(self, dimension: int, grid: Grid, config: RepertoireConfig, seed: int):
        from ribs.archives import GridArchive
        from ribs.schedulers import Scheduler

        self.grid, self.worlds = grid, config.worlds
        self.archive = GridArchive(solution_dim=dimension, dims=list(grid.cells), ranges=list(grid.ranges),
                                   seed=seed, extra_fields={"worlds": ((config.worlds,), np.float64)})
        self.scheduler = Scheduler(self.archive, _emitters(self.archive, dimension, config, seed))

    def ask(self) -> np.ndarray:
        asked: np.ndarray = np.clip(self.scheduler.ask(), 0.0, 1.0)  # float noise past a bound
        return asked

    def tell(self, batch: BatchMessage) -> None:
        self.scheduler.tell(np.asarray(batch.fitness, dtype=float), np.asarray(batch.descriptors, dtype=float),
                            worlds=np.asarray(batch.worlds, dtype=float))

    def add(self, batch: BatchMessage) -> None:
        """Put a recorded batch's evaluations in the archive, as telling it would, without the
        emitters (which pair a tell with their own ask): the archive of a map read back."""
        self.archive.add(np.asarray(batch.policies, dtype=float), np.asarray(batch.fitness, dtype=float),
                         np.asarray(batch.descriptors, dtype=float), worlds=np.asarray(batch.worlds, dtype=float))

    def replay(self, batches: list[BatchMessage]) -> None:
        """Tell the recorded batches in order, checking each ask against the record."""
        for batch in batches:
            asked = self.ask()
            recorded = np.asarray(batch.policies, dtype=float)
            if asked.shape != recorded.shape or not np.allclose(asked, recorded, rtol=0.0, atol=POLICY_TOLERANCE):
                raise RecordError(f"cannot resume the map: batch {batch.number} asks other policies than the record "
                                  f"holds; it was made by another seed, config or pyribs version, so build a new one")
            self.tell(batch)

    def elites(self) -> list[EliteMessage]:
        """Every filled cell's elite, in cell order."""
        data = self.archive.data()
        order = np.argsort(data["index"])
        return [EliteMessage(cell=[int(c) for c in self.archive.int_to_grid_index([data["index"][i]])[0]],
                             policy=data["solution"][i].tolist(), fitness=float(data["objective"][i]),
                             descriptors=data["measures"][i].tolist(), worlds=data["worlds"][i].tolist())
                for i in order]

    def line(self, evaluated: int, total: int, rate: float) -> str:
        """The live progress line."""
        stats, cells = self.archive.stats, int(np.prod(self.grid.cells))
        best = f"{stats.obj_max:.4g}" if stats.obj_max is not None else "-"
        eta = (total - evaluated) / rate if rate > 0 else math.inf
        return (f"repertoire {evaluated}/{total} evaluations  {stats.num_elites}/{cells} cells "
                f"({100 * stats.coverage:.0f}%)  best {best}  {rate:.1f} eval/s  eta {_duration(eta)}")


def _emitters(archive: ArchiveBase, dimension: int, config: RepertoireConfig, seed: int) -> list[EmitterBase]:
    """What proposes each batch: one Iso+LineDD emitter from uniform random policies, or
    ``cma_emitters`` CMA-ME emitters (Fontaine et al. 2020: CMA-ES ranked by how much each
    solution improves the archive, restarted where it stops improving), each from its own random
    policy, sharing the batch. Both are seeded from the map's seed, so a resume asks the same."""
    bounds = [(0.0, 1.0)] * dimension
    rng = np.random.default_rng(seed)
    if config.emitter == "isoline":
        from ribs.emitters import IsoLineEmitter

        return [IsoLineEmitter(archive, iso_sigma=config.iso_sigma, line_sigma=config.line_sigma,
                               initial_solutions=rng.random((config.batch, dimension)), bounds=bounds,
                               batch_size=config.batch, seed=seed + 1)]
    from ribs.emitters import EvolutionStrategyEmitter

    count = config.cma_emitters
    if config.batch < 2 * count:
        raise ConfigError(f"repertoire.batch={config.batch} cannot be shared by repertoire.cma_emitters={count}: "
                          f"each CMA-ES needs at least 2 policies a batch; set repertoire.batch={2 * count} or more, "
                          f"or fewer emitters")
    shares = [config.batch // count + (1 if i < config.batch % count else 0) for i in range(count)]
    return [EvolutionStrategyEmitter(archive, x0=rng.random(dimension), sigma0=config.cma_sigma, ranker="2imp",
                                     selection_rule="filter", restart_rule="no_improvement", bounds=bounds,
                                     batch_size=share, seed=seed + 1 + i)
            for i, share in enumerate(shares)]


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "-"
    minutes, s = divmod(int(round(seconds)), 60)
    return f"{minutes}m{s:02d}s" if minutes else f"{s}s"


# ----------------------------------------------------------------------------- the build


def metadata(run_plan: RunPlan, grid: Grid, dimension: int) -> dict[str, dict[str, str]]:
    """The record's metadata: versions, the resolved config, the plugins, the gait, the robot, the grid."""
    from gaitlab.repertoire.evaluate import Evaluator

    settings = run_plan.settings.repertoire
    evaluator = Evaluator(run_plan, settings.worlds)
    try:
        gait, robot = evaluator.executor.gait, evaluator.robot
        described = json.dumps(robot.describe(), default=str)
    finally:
        evaluator.close()   # built for its facts only; the workers build their own
    names = {kind: f"{c.info.name} ({c.info.distribution} {c.info.version})"
             for kind, c in run_plan.choices.items() if kind != "optimiser"}
    return {
        "gaitlab": {"version": gaitlab.__version__, "kind": "repertoire", "python": platform.python_version(),
                    "seed": str(run_plan.seed), "protocol": json.dumps(dataclasses.asdict(run_plan.protocol))},
        "config": {"yaml": run_plan.config_yaml},
        "plugins": names,
        "gait": {"name": gait.name, "dimension": str(dimension),
                 "parameters": json.dumps([dataclasses.asdict(p) for p in gait.parameters])},
        "robot": {"name": run_plan.choices["robot"].info.name, "simulator": json.dumps(robot.simulator),
                  "describe": described},
        "repertoire": {"descriptors": json.dumps(list(grid.names)), "ranges": json.dumps(list(grid.ranges)),
                       "cells": json.dumps(list(grid.cells)), "worlds": str(settings.worlds),
                       "batch": str(settings.batch), "evaluations": str(_batches(settings) * settings.batch),
                       "emitter": json.dumps(_emitter_facts(settings))},
    }


def _emitter_facts(settings: RepertoireConfig) -> dict[str, object]:
    if settings.emitter == "isoline":
        return {"name": "IsoLineEmitter", "iso_sigma": settings.iso_sigma, "line_sigma": settings.line_sigma}
    return {"name": "EvolutionStrategyEmitter", "es": "cma_es", "ranker": "2imp", "emitters": settings.cma_emitters,
            "sigma0": settings.cma_sigma}


def _batches(settings: RepertoireConfig) -> int:
    return math.ceil(settings.evaluations / settings.batch)


@dataclass
class BuildSummary:
    """How a build ended: the record, the evaluations in it, the elites and the wall time."""

    path: Path
    evaluations: int
    elites: int
    cells: int
    best: float
    elapsed_s: float
    where: str


class Builder:
    """One build (or the rest of one): the pool, MAP-Elites and the record, batch after batch."""

    def __init__(self, run_plan: RunPlan, say: Say | None = None):
        self.plan, self.say = run_plan, say
        self.settings = run_plan.settings.repertoire
        self.grid = Grid.of(self.settings)
        gait = run_plan.choices["gait"]
        self.dimension = gait.info.cls(gait.config).dimension
        self.map = MapElites(self.dimension, self.grid, self.settings, run_plan.seed)
        self.batches: list[BatchMessage] = []
        self.earlier_s = 0.0   # wall time of the build before this process (a resume's)
        self.resumed = 0       # evaluations already recorded when this process started

    def run(self, open_record: Callable[[], MapRecorder]) -> BuildSummary:
        """Evaluate the remaining batches into the record ``open_record()`` makes; finish it with the elites."""
        pool = pool_for(Spec(self.plan.config_yaml, self.settings.worlds), self.settings.workers,
                        self.settings.cluster)
        started = time.monotonic()
        try:
            with open_record() as recorder:
                for number in range(len(self.batches) + 1, _batches(self.settings) + 1):
                    self._batch(number, pool, recorder, started)
                recorder.write_elites(self.map.elites(), len(self.batches))
        finally:
            pool.close()
        return self._summary(recorder.path, pool.where, time.monotonic() - started)

    def _batch(self, number: int, pool: Pool, recorder: MapRecorder, started: float) -> None:
        policies = self.map.ask()
        scored = pool.evaluate(policies.tolist())
        elapsed = self.earlier_s + time.monotonic() - started
        batch = BatchMessage(number, policies.tolist(), [e.fitness for e in scored], [e.descriptors for e in scored],
                             [e.worlds for e in scored], [e.outcomes for e in scored], elapsed)
        recorder.write_batch(batch)  # on disk before MAP-Elites is told: a kill now loses nothing
        self.map.tell(batch)
        self.batches.append(batch)
        if self.say:
            evaluated, spent = len(self.batches) * self.settings.batch, time.monotonic() - started
            rate = (evaluated - self.resumed) / spent if spent > 0 else 0.0
            self.say(self.map.line(evaluated, _batches(self.settings) * self.settings.batch, rate))

    def _summary(self, path: Path, where: str, elapsed_s: float) -> BuildSummary:
        stats = self.map.archive.stats
        return BuildSummary(path, len(self.batches) * self.settings.batch, int(stats.num_elites),
                            int(np.prod(self.grid.cells)), float(stats.obj_max or math.nan),
                            self.earlier_s + elapsed_s, where)


def build(run_plan: RunPlan, out_dir: Path, say: Say | None = None) -> BuildSummary:
    """Build a map into ``out_dir/repertoire.mcap`` as the plan's ``repertoire`` settings say."""
    gait = run_plan.choices["gait"]
    info = metadata(run_plan, Grid.of(run_plan.settings.repertoire),  # builds the robot: a real one is refused here
                    gait.info.cls(gait.config).dimension)
    builder = Builder(run_plan, say)
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    path = Path(out_dir) / MAP_RECORD
    return builder.run(lambda: MapRecorder(path, info))


def resume(folder: str | Path, say: Say | None = None) -> BuildSummary:
    """Go on with a map cut off by a kill: its batches replayed into MAP-Elites, then the rest built."""
    from gaitlab import composition
    from gaitlab.registry import Registry

    path = find_map(folder)
    record = read_map(path)
    if record.elites_whole:
        raise ConfigError(f"the map in {path} is finished ({len(record.batches)} batches); build a larger one "
                          f"with `gaitlab repertoire repertoire.evaluations=N` in a new folder")
    registry = Registry.load()
    run_plan = composition.plan(composition.config_from_yaml(record.config_yaml, registry), registry)
    builder = Builder(run_plan, say)
    kept = record.whole_batches   # after a damaged batch, the rest is evaluated again (the same policies)
    builder.map.replay(kept)
    builder.batches = list(kept)
    builder.earlier_s = kept[-1].elapsed_s if kept else 0.0
    builder.resumed = len(kept) * builder.settings.batch
    if say:
        say(f"gaitlab: resuming the map in {path}: {len(kept)} batches kept")
    return builder.run(lambda: _reopen(path, record, kept, say))


def _reopen(path: Path, record: MapRecord, kept: list[BatchMessage], say: Say | None) -> MapRecorder:
    """The record written again (its metadata and the kept batches) into a partial copy that then
    replaces it; a damaged original is kept beside it, as a run's record is."""
    partial = path.with_name(f".{path.name}.partial")
    partial.unlink(missing_ok=True)  # left by a kill during an earlier copy; the record itself is intact
    recorder = MapRecorder(partial, {name: {k: v for k, v in data.items() if k != "crc32"}
                                     for name, data in record.metadata.items() if name != DONE_METADATA})
    try:
        for batch in kept:
            recorder.write_batch(batch)
    except BaseException:
        recorder.close()
        partial.unlink(missing_ok=True)
        raise
    if record.damage:
        _say_damage(path, record, kept, keep_damaged_original(path), say)
    os.replace(partial, path)
    sync_folder(path.parent)
    recorder.path = path
    return recorder


def _say_damage(path: Path, record: MapRecord, kept: list[BatchMessage], original: Path, say: Say | None) -> None:
    """What the damage cost: the batches kept, the ones evaluated again, where the original is."""
    again = len(record.batches) - len(kept)
    redone = f"; {again} readable batches after the damage are evaluated again" if again else ""
    text = (f"gaitlab: {path} was damaged: {'; '.join(record.damage)}; batches 1 to {len(kept)} are kept{redone}, "
            f"and the original file is kept as {original}")
    if say:
        say(text)
    else:
        console.say(text, sys.stderr)


def find_map(run: str | Path) -> Path:
    """The map's record: ``run`` itself (a file) or ``run/repertoire.mcap``."""
    path = Path(run)
    found = path / MAP_RECORD if path.is_dir() else path
    if not found.is_file():
        raise ConfigError(f"{path} holds no map ({MAP_RECORD}); give the run folder of `gaitlab repertoire` "
                          f"or its {MAP_RECORD}")
    return found


def is_map_folder(run: str | Path) -> bool:
    """Whether ``run`` is a map's folder or record (for the commands that take runs and maps alike)."""
    path = Path(run)
    return (path / MAP_RECORD).is_file() or (path.is_file() and path.name.endswith(MAP_RECORD))
