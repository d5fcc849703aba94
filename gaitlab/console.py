"""What a run prints: a live line per trial and the end-of-run summary."""

from __future__ import annotations

import sys
import time
from typing import TYPE_CHECKING, TextIO

if TYPE_CHECKING:
    from gaitlab.registry import Registry
    from gaitlab.runner import Run, RunSummary, TrialResult


def clock(seconds: float) -> str:
    """Seconds as H:MM:SS."""
    seconds = max(0, int(round(seconds)))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


def progress_line(run: Run, result: TrialResult, stream: TextIO | None = None) -> None:
    """``trial k/N  fitness  best  elapsed  ETA`` for the trial that just finished."""
    done, budget = len(run.results) + 1, run.plan.budget
    elapsed = time.monotonic() - run.started
    eta = elapsed / done * (budget - done)
    record = result.record
    print(f"trial {done:>{len(str(budget))}}/{budget}  fitness {record.fitness:10.1f}  "
          f"best {record.best_so_far:10.1f}  elapsed {clock(elapsed)}  eta {clock(eta)}",
          file=stream or sys.stdout, flush=True)


def summary_text(summary: RunSummary) -> str:
    """The end-of-run report: the recommended policy in physical units and where the record is."""
    plan, rec = summary.plan, summary.recommendation
    names = {kind: choice.info.name for kind, choice in plan.choices.items()}
    best = summary.best_observed.record
    lines = [
        f"gaitlab: {len(summary.results)} trials of gait {names['gait']} on robot {names['robot']} "
        f"with optimiser {names['optimiser']} (seed {plan.seed}) in {clock(summary.elapsed_s)}",
        f"recommended policy ({rec.basis}, fitness {rec.estimate:.1f}):",
        *(f"  {name:<18} {value:8.2f} {summary.units[name]}" for name, value in summary.physical.items()),
        f"best single trial: #{best.index} with fitness {best.fitness:.1f}",
        f"record: {summary.record_path}",
    ]
    return "\n".join(lines)


def plugins_table(registry: Registry) -> str:
    """Every installed plugin: kind, name, distribution, version, entry point; then load failures."""
    rows = [("KIND", "NAME", "DISTRIBUTION", "VERSION", "ENTRY POINT")]
    rows += [(i.kind, i.name, i.distribution, i.version, i.entry_point) for i in registry.all()]
    widths = [max(len(row[col]) for row in rows) for col in range(len(rows[0]) - 1)]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(row, widths)) + "  " + row[-1] for row in rows]
    lines += [f"failed: {line}" for line in registry.failures]
    return "\n".join(line.rstrip() for line in lines)
