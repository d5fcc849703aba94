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
    """``trial k/N  fitness  best  elapsed  ETA`` for the attempt that just finished, with its
    outcome when it is not ``ok``. The ETA is the pace of this process so far (trials, rests
    and operator waits), within ``budget_minutes``."""
    record = result.record
    budget = run.plan.budget
    elapsed = time.monotonic() - run.started
    if record.retest:
        label = f"retest {record.retest['of']} #{record.retest['repeat']}"
    else:
        label = f"trial {record.index + 1:>{len(str(budget))}}/{budget}"
    extra = "" if record.outcome == "ok" and record.action in ("tell", "retest") else \
        f"  {record.outcome} -> {record.action}{': ' + record.reason if record.reason else ''}"
    print(f"{label}  fitness {record.fitness:10.1f}  best {record.best_so_far:10.1f}  "
          f"elapsed {clock(elapsed)}  eta {clock(run.eta_s())}{extra}", file=stream or sys.stdout, flush=True)


def summary_text(summary: RunSummary) -> str:
    """The end-of-run report: the recommended policy in physical units and where the record is."""
    plan, rec = summary.plan, summary.recommendation
    names = {kind: choice.info.name for kind, choice in plan.choices.items()}
    lines = [
        f"gaitlab: {len(summary.results)} trials of gait {names['gait']} on robot {names['robot']} "
        f"with optimiser {names['optimiser']} (seed {plan.seed}) in {clock(summary.elapsed_s)}",
    ]
    if summary.stopped:
        lines.append(f"stopped: {summary.stopped}")
    if rec is not None:
        lines.append(f"recommended policy ({rec.basis}, fitness {rec.estimate:.1f}):")
        lines += [f"  {name:<18} {value:8.2f} {summary.units[name]}" for name, value in summary.physical.items()]
    lines += _retest_lines(summary)
    if summary.results:
        best = summary.best_observed.record
        lines.append(f"best single trial: #{best.index} with fitness {best.fitness:.1f}")
    lines += _flagged_lines(summary)
    if rec is None:
        lines.append(f"gaitlab resume {summary.record_path.parent} continues the run")
    lines.append(f"record: {summary.record_path}")
    return "\n".join(lines)


def _retest_lines(summary: RunSummary) -> list[str]:
    lines = []
    for r in summary.retests:
        others = f", {r.others} not ok" if r.others else ""
        lines.append(f"  re-test {r.source:<16} mean {r.mean:10.1f}  sd {r.std:8.1f}  over {len(r.values)} runs{others}")
    return ["re-tests (never told to the optimiser):", *lines] if lines else []


def _flagged_lines(summary: RunSummary) -> list[str]:
    flagged = summary.flagged
    if not flagged:
        return []
    lines = [f"flagged trials ({len(flagged)}):"]
    lines += [f"  #{r.index} {r.outcome} -> {r.action} (fitness {r.fitness:.1f}): {r.reason}" for r in flagged[:10]]
    return lines + ([f"  ... and {len(flagged) - 10} more"] if len(flagged) > 10 else [])


def plugins_table(registry: Registry) -> str:
    """Every installed plugin: kind, name, distribution, version, entry point; then load failures."""
    rows = [("KIND", "NAME", "DISTRIBUTION", "VERSION", "ENTRY POINT")]
    rows += [(i.kind, i.name, i.distribution, i.version, i.entry_point) for i in registry.all()]
    widths = [max(len(row[col]) for row in rows) for col in range(len(rows[0]) - 1)]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(row, widths)) + "  " + row[-1] for row in rows]
    lines += [f"failed: {line}" for line in registry.failures]
    return "\n".join(line.rstrip() for line in lines)
