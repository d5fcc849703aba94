"""What a run prints: a live line per attempt and the end-of-run summary.

Lines go to stdout. A closed stdout (``gaitlab ... | head``) must not stop a run on a robot, so
a write that finds the pipe closed sends the rest of the output to /dev/null and the run goes on.
"""

from __future__ import annotations

import logging
import os
import sys
from typing import TYPE_CHECKING, TextIO

from gaitlab.events import Action, Kind, Outcome, TrialEvent
from gaitlab.operator import clock
from gaitlab.summary import RunSummary, Status

if TYPE_CHECKING:
    from gaitlab.registry import Registry

LOG = logging.getLogger("gaitlab")


def say(text: str, stream: TextIO | None = None) -> None:
    """Print a line; a closed pipe silences the rest of the output instead of raising."""
    stream = stream or sys.stdout
    try:
        print(text, file=stream, flush=True)
    except BrokenPipeError:
        silence(stream)
    except ValueError:  # the stream was closed
        pass


def silence(stream: TextIO) -> None:
    """Send the rest of ``stream``'s output nowhere (its reader is gone)."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, stream.fileno())
    except (OSError, ValueError):
        pass
    finally:
        os.close(devnull)


def progress_line(event: TrialEvent, status: Status) -> str:
    """``trial k/N  fitness  best  elapsed  eta`` for an attempt, with its outcome when not ``ok``."""
    if event.kind is Kind.TRIAL or event.kind is Kind.ATTEMPT:
        label = f"trial {event.number:>{len(str(status.budget))}}/{status.budget}"
        label += f" attempt {event.attempt}" if event.attempt > 1 else ""
    elif event.kind is Kind.RETEST and event.retest is not None:
        label = f"re-test {event.number} ({event.retest.source} #{event.retest.repeat})"
    else:
        label = event.label
    fitness = f"{event.fitness:10.1f}" if event.measured else f"{'-':>10}"
    best = f"{event.best_so_far:10.1f}" if event.best_so_far == event.best_so_far else f"{'-':>10}"
    quiet = event.outcome is Outcome.OK and event.action in (Action.TELL, Action.NONE)
    extra = "" if quiet else f"  {event.outcome.value} -> {event.action.value}" + \
        (f": {event.reason}" if event.reason else "")
    prefix = f"[{status.label}] " if status.label else ""
    return (f"{prefix}{label}  fitness {fitness}  best {best}  elapsed {clock(status.elapsed_s)}  "
            f"eta {clock(status.eta_s)}{extra}")


def print_progress(event: TrialEvent, status: Status) -> None:
    """The live line of an attempt, printed (and logged to the run's gaitlab.log)."""
    line = progress_line(event, status)
    LOG.info(line)
    say(line)


def say_logged(text: str) -> None:
    """A line printed and logged to the run folder's gaitlab.log (a map's progress and summary)."""
    LOG.info(text)
    say(text)


def log_progress(event: TrialEvent, status: Status) -> None:
    """The live line of an attempt, only to the run's log (``live=false``)."""
    LOG.info(progress_line(event, status))


def summary_text(summary: RunSummary) -> str:
    """The end-of-run report: the recommended policy in physical units and where the record is."""
    plan, rec = summary.plan, summary.recommendation
    names = {kind: choice.info.name for kind, choice in plan.choices.items()}
    lines = [f"gaitlab: {len(summary.trials)} trials of gait {names['gait']} on robot {names['robot']} "
             f"with optimiser {names['optimiser']} (seed {plan.seed}) in {clock(summary.elapsed_s)}"]
    if summary.stopped:
        lines.append(f"stopped: {summary.stopped}")
    if rec is not None:
        lines.append(f"recommended policy ({rec.basis}, fitness {rec.estimate:.1f}):")
        lines += [f"  {name:<18} {value:8.2f} {summary.units[name]}" for name, value in summary.physical.items()]
        if summary.clipped:
            refused = plan.settings.limits == "refuse"
            lines.append(("  the robot refuses it (limits=refuse; limits=clip clips instead): " if refused else
                          "  the robot plays it within its joint limits: ") + "; ".join(summary.clipped))
    lines += _retest_lines(summary)
    best = summary.best_observed
    if best is not None:
        lines.append(f"best single trial: #{best.number} with fitness {best.fitness:.1f}")
    lines += _flagged_lines(summary)
    if summary.robot_line:
        lines.append(summary.robot_line)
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
    for e in flagged[:10]:
        fitness = f"fitness {e.fitness:.1f}" if e.measured else "not measured"
        told = "nothing" if e.told is None else f"{e.told:g}"
        lines.append(f"  #{e.number} {e.outcome.value} -> {e.action.value} ({fitness}, told {told}): {e.reason}")
    return lines + ([f"  ... and {len(flagged) - 10} more"] if len(flagged) > 10 else [])


def plugins_table(registry: Registry) -> str:
    """Every installed plugin: kind, name, distribution, version, entry point; then load failures."""
    rows = [("KIND", "NAME", "DISTRIBUTION", "VERSION", "ENTRY POINT")]
    rows += [(i.kind, i.name, i.distribution, i.version, i.entry_point) for i in registry.all()]
    widths = [max(len(row[col]) for row in rows) for col in range(len(rows[0]) - 1)]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(row, widths)) + "  " + row[-1] for row in rows]
    lines += [f"failed: {line}" for line in registry.failures]
    return "\n".join(line.rstrip() for line in lines)
