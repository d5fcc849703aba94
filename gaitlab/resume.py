"""``gaitlab resume RUN``: continue a run that was cut off, into the same record.

A run stopped by Ctrl-C, a crash, SIGKILL or a power cut keeps every finished trial in its
record. Resuming rebuilds the run from the config recorded in that file (not from today's
presets), tells a fresh optimiser of the same config and seed each finished trial in order
(checking every ask against the recorded policy), and runs the remaining trials. The robot's
per-trial noise comes from (seed, trial index), so the resumed trials are the trials the
uninterrupted run would have had. A trial that was in flight is run again; no finished trial is.
Each trial is told what the record says it was told (its fitness, a penalty, or nothing when it
was dropped), and the retried attempts of the trial that was cut off count for its outcome policy.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Callable

import gaitlab
from gaitlab import composition, runner
from gaitlab.errors import ConfigError, RecordError
from gaitlab.operator import Operator
from gaitlab.recording import Record, read_record
from gaitlab.registry import Registry

DEFAULT_RECORD = "trials.mcap"


def find_record(run: str | Path) -> Path:
    """The record of a run folder (or the record itself, when given a file)."""
    run = Path(run)
    if run.is_file():
        return run
    if not run.is_dir():
        raise ConfigError(f"{run} is neither a run folder nor a record; give a run's folder (outputs/DATE/TIME)")
    path = run / _record_name(run)
    if not path.is_file():
        raise RecordError(f"{run} holds no {path.name}; give the folder of a gaitlab run")
    return path


def _record_name(folder: Path) -> str:
    # A run may have renamed its record (record=...); Hydra's saved config says so.
    saved = folder / ".hydra" / "config.yaml"
    if saved.is_file():
        for line in saved.read_text().splitlines():
            if line.startswith("record:"):
                return line.split(":", 1)[1].strip().strip("'\"") or DEFAULT_RECORD
    return DEFAULT_RECORD


def load_run(path: Path, registry: Registry, overrides: list[str] = ()) -> tuple[Record, runner.RunPlan]:
    """A record and the run plan rebuilt from its recorded config (with ``overrides`` applied)."""
    record = read_record(path)
    config = record.metadata.get("config", {}).get("yaml")
    if not config:
        raise RecordError(f"{path} holds no config metadata; it was not written by a gaitlab run")
    plan = runner.plan(composition.config_from_yaml(config, registry, list(overrides)), registry)
    plan.record = path.name
    return record, plan


def resume(run: str | Path, registry: Registry, overrides: list[str] = (),
           progress: Callable[[runner.Run, runner.TrialResult], None] | None = None,
           operator: Callable[[runner.RunPlan], Operator] | None = None) -> runner.RunSummary:
    """Continue the run in ``run`` to its budget (``budget=N`` among the overrides extends it).

    ``operator`` makes the operator (console) for the rebuilt plan; none by default.
    ``progress`` is called after each trial unless the run's config (or an override) says live=false.
    """
    path = find_record(run)
    record, plan = load_run(path, registry, overrides)
    _check_resumable(path, record, plan)
    run_ = runner.Run(plan, path.parent, progress if plan.live else None, operator(plan) if operator else None)
    return run_.resume(record, _note(record, len(record.trials)))


def _check_resumable(path: Path, record: Record, plan: runner.RunPlan) -> None:
    indices = [t.record.index for t in record.trials]
    if indices != list(range(len(indices))):
        raise RecordError(f"{path} holds trials {indices[:10]}..., not 0, 1, 2, ... in order; it cannot be resumed")
    if len(indices) >= plan.budget and record.recommendation is not None:
        raise ConfigError(f"the run in {path.parent} is complete ({len(indices)} of {plan.budget} trials); "
                          f"to go on, give a larger budget: gaitlab resume {path.parent} budget={len(indices) + 50}")
    if len(indices) > plan.budget:
        raise ConfigError(f"the run already has {len(indices)} trials, more than budget={plan.budget}; "
                          f"give budget={len(indices)} or more")


def _note(record: Record, kept: int) -> dict[str, str]:
    """The ``resume`` metadata record: every resume of this run so far, this one last."""
    history = json.loads(record.metadata.get("resume", {}).get("history", "[]"))
    history.append({"at": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "kept_trials": kept,
                    "gaitlab": gaitlab.__version__, "problem": record.problem})
    return {"history": json.dumps(history), "count": str(len(history))}
