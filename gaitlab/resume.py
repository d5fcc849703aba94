"""``gaitlab resume RUN``: continue a run that was cut off, into the same record.

A run stopped by Ctrl-C, a signal, a crash, SIGKILL or a power cut keeps every finished trial
in its record. Resuming rebuilds the run from the config recorded in that file (not from
today's presets), with the overrides given, tells a fresh optimiser of the same config and seed
each finished trial in order (checking every ask against the recorded policy), and runs the
rest (:mod:`gaitlab.continuation` says exactly what is kept and what runs again). The robot's
per-trial noise comes from (seed, trial number), so the resumed trials are the trials the
uninterrupted run would have had.

Everything that can fail is checked before the record is touched: the folder's lock (one
process per run), the record, the config and overrides, and every recorded ask. The continued
record is written as a copy beside the original that atomically replaces it; when the reading
found damage, the original is kept beside it (``trials.mcap.damaged-DATE``) and what was lost is
said on screen. The record's ``resume`` metadata lists every resume with its overrides.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Callable

import gaitlab
from gaitlab import composition, console, priors
from gaitlab.composition import RunPlan
from gaitlab.continuation import Continuation, continuation
from gaitlab.errors import ConfigError, RecordError
from gaitlab.operator import Operator
from gaitlab.recording import Record, RecordedEvent, Recorder, read_record, sync_folder
from gaitlab.recording.writer import keep_damaged_original
from gaitlab.registry import Registry
from gaitlab.runfolder import command_line, find_record, locked
from gaitlab.runner import Progress, Run, Told, Watch, recorded_settings
from gaitlab.summary import RunSummary
from gaitlab.trials import LiveSamples

RESUME_METADATA = "resume"


def load_run(path: Path, registry: Registry, overrides: Sequence[str] = ()) -> tuple[Record, RunPlan]:
    """A record and the run plan rebuilt from its recorded config (with ``overrides`` applied)."""
    record = read_record(path)
    if not record.config_yaml:
        raise RecordError(f"{path} holds no readable config metadata; it was not written by a gaitlab run"
                          + (f" or it is damaged ({record.problem})" if record.problem else ""))
    cfg = composition.config_from_yaml(record.config_yaml, registry, list(overrides))
    plan = composition.plan(cfg, registry, priors.from_metadata(record.metadata.get(priors.PRIOR_METADATA, {}),
                                                                str(cfg.prior)))
    plan.record = path.name
    return record, plan


def resume(run: str | Path, registry: Registry, overrides: Sequence[str] = (), progress: Progress | None = None,
           operator: Callable[[RunPlan], Operator] | None = None, say: Callable[[str], None] | None = None,
           label: str = "", watch: Watch | None = None, samples: LiveSamples | None = None,
           told: Told | None = None) -> RunSummary:
    """Continue the run in ``run`` to its budget (``budget=N`` among the overrides extends it).

    ``operator`` makes the operator (console) for the rebuilt plan; none by default. ``progress``
    is called after each attempt unless the run's config (or an override) says live=false.
    ``say`` receives what the reading found wrong with the record (stderr by default); ``watch``
    is told of the run (its recorded trials) as it starts and of each new attempt, ``samples``
    and ``told`` as :func:`gaitlab.runner.run` says.
    """
    path = find_record(run)
    with locked(path.parent, command_line()):
        record, plan = load_run(path, registry, overrides)
        if record.plays and not record.trials:
            raise ConfigError(f"{path} is the record of `gaitlab play`, not of a run; resume the run it played")
        cont = _continuation(path, record, plan)
        quiet = console.log_progress  # live=false: the lines go to the run's log only
        with recorded_settings():
            worker = Run(plan, path.parent, progress if plan.live else quiet, operator(plan) if operator else None,
                         label, watch, samples, told)
        reopen = _Reopen(path, record, cont, lambda: _metadata(record, worker.metadata(), plan, cont, overrides),
                         say or _stderr)
        return worker.resume(record.events, cont, reopen, finished=record.recommendation is not None)


def _continuation(path: Path, record: Record, plan: RunPlan) -> Continuation:
    events = [e.event for e in record.events]
    try:
        return continuation(events, plan.budget, plan.settings.retest.every, record.recommendation is not None)
    except ConfigError as exc:
        raise ConfigError(f"{path.parent}: {exc} (gaitlab resume {path.parent} budget=N)") from None


#: the ``gaitlab`` metadata a resume writes afresh (the rest stays as the run first recorded it)
RESUMED_FACTS = ("budget", "samples", "format")


def _metadata(record: Record, fresh: dict[str, dict[str, str]], plan: RunPlan, cont: Continuation,
              overrides: Sequence[str]) -> dict[str, dict[str, str]]:
    """The continued record's metadata: as recorded (a damaged record as this run would write it),
    with the config now in effect and this resume added to the history."""
    metadata = {**fresh, **{name: dict(data) for name, data in record.metadata.items() if name != RESUME_METADATA}}
    metadata["config"] = {"yaml": plan.config_yaml}
    # what the resumed run decides: its budget, whether it writes samples (the writer reads this),
    # and the format it writes (a first-format record is continued in the current one)
    metadata["gaitlab"] = {**metadata.get("gaitlab", {}),
                           **{k: fresh["gaitlab"][k] for k in RESUMED_FACTS if k in fresh.get("gaitlab", {})}}
    history = json.loads(record.metadata.get(RESUME_METADATA, {}).get("history", "[]"))
    history.append({"at": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "kept_trials": cont.trials,
                    "overrides": list(overrides), "gaitlab": gaitlab.__version__, "problem": record.problem,
                    "left_out": cont.left_out})
    metadata[RESUME_METADATA] = {"history": json.dumps(history), "count": str(len(history))}
    return metadata


class _Reopen:
    """Writes the continued record: the kept events into a partial copy that replaces the record."""

    def __init__(self, path: Path, record: Record, cont: Continuation,
                 metadata: Callable[[], dict[str, dict[str, str]]], say: Callable[[str], None]):
        self.path, self.record, self.cont, self.metadata, self.say = path, record, cont, metadata, say

    def __call__(self) -> Recorder:
        partial = self.path.with_name(f".{self.path.name}.partial")
        partial.unlink(missing_ok=True)  # left by a crash during an earlier copy; the record is intact
        try:
            recorder = Recorder.into(partial, self.path, self.metadata())
        except BaseException:   # e.g. a full disk: no partial copy is left to fill it further
            partial.unlink(missing_ok=True)
            raise
        try:
            for index in self.cont.keep:
                kept: RecordedEvent = self.record.events[index]
                recorder.write(kept.event, kept.telemetry)
        except BaseException:
            recorder.abandon()
            partial.unlink(missing_ok=True)
            raise
        self._replace(partial)
        return recorder

    def _replace(self, partial: Path) -> None:
        if self.record.damage:
            kept = keep_damaged_original(self.path)
            self.say(f"gaitlab: {self.path} was damaged: {'; '.join(self.record.damage)}; every event that reads "
                     f"is kept ({self.cont.trials} trials), and the original file is kept as {kept}")
        os.replace(partial, self.path)
        sync_folder(self.path.parent)


def _stderr(text: str) -> None:
    print(text, file=sys.stderr, flush=True)
