"""The live page of the jobs this process runs (``web.enabled=true``).

One page per process, started by the first job that asks for it and kept for the jobs after it
(a sweep on the basic launcher runs its jobs one after another in one process: the page shows
each and the optimiser x gait grid). The job's state is fed from the run's watch hook (the
events as recorded, each with its telemetry) and from the operator's listeners (what the console
says, what it waits for); the buttons go to the operator's :meth:`~gaitlab.operator.Operator.submit`,
the console's own code path. A page that cannot start (its port in use) is a warning: the run
goes on without it.
"""

from __future__ import annotations

import atexit
import logging
import sys
import time
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np

from gaitlab.operator import Console, Operator
from gaitlab.recording.samples import side_view
from gaitlab.web.state import JobState

if TYPE_CHECKING:
    from gaitlab.events import TrialEvent
    from gaitlab.runner import Run
    from gaitlab.settings import WebConfig
    from gaitlab.summary import RunSummary
    from gaitlab.trials import Measured
    from gaitlab.web.server import Page

LOG = logging.getLogger("gaitlab")
#: rows of a recommended gait's cycle the page animates its legs through
WALK_STEPS = 48
_page: Page | None = None  # the process's page, once started


def page_for(settings: WebConfig, out: TextIO | None = None) -> Page | None:
    """The process's page (started, its URL printed, on first use); None when it cannot start."""
    global _page
    if _page is not None:
        return _page
    from gaitlab.web.server import Page

    page = Page(settings.host, settings.port)
    try:
        url = page.start()
    except Exception as exc:  # the page is never a reason for the run not to go on
        LOG.warning("gaitlab: the live page is not served: %s; the run goes on (web.port=0 takes any free port)",
                    exc)
        return None
    _page = page
    atexit.register(page.stop)
    announce(page, url, out)
    return page


def announce(page: Page, url: str, out: TextIO | None = None) -> None:
    """Print the page's URL (and, when it needs a token, a QR code a phone can scan)."""
    from gaitlab import console

    out = out or sys.stdout
    console.say(f"gaitlab: live page {url}", out)
    LOG.info("live page %s", url.split("?")[0])
    if page.token:
        _qr(url, out)


def _qr(url: str, out: TextIO) -> None:
    try:
        import segno

        segno.make(url, error="l").terminal(out=out, compact=True)
    except Exception:  # no QR code is no reason to stop: the URL is printed above it
        LOG.debug("no QR code for the page", exc_info=True)


def operator_state(operator: Operator) -> dict[str, Any]:
    """What the page's buttons need to know of the operator: what it waits for, for how long."""
    state: dict[str, Any] = {"console": isinstance(operator, Console), "stopping": operator.stop_requested}
    if isinstance(operator, Console):
        left = max(0.0, operator.review_ends - time.monotonic()) if operator.reviewing else 0.0
        state.update(waiting=operator.waiting, reviewing=operator.reviewing, review_left_s=left,
                     review_s=operator.review_s, paused=operator.paused)
    return state


def leg_walk(run: Run, policy: np.ndarray) -> dict[str, Any] | None:
    """One cycle of a policy's legs in side view (each leg's hip, coxa end, knee and foot, m) for the
    page's animation: the gait's table through the links the robot declares (None: it declares none)."""
    motion = run.robot.motion()
    if motion is None:
        return None
    table = run.gait.render(policy, WALK_STEPS)
    legs = side_view(np.asarray(table.angles, dtype=float), table.joints, motion)
    if not legs:
        return None
    return {"period_s": run.plan.protocol.steps * run.plan.protocol.step_period_s,
            "legs": legs}


class LiveJob:
    """One running job on the page: fed by the run's watch hook and by its operator."""

    def __init__(self, page: Page, label: str, folder: str, operator: Operator):
        self.page, self.operator = page, operator
        self.state = JobState(label or folder, folder)
        page.add_job(self.state, operator)
        operator.listeners.append(self._heard)
        self.state.set_operator(operator_state(operator))

    def _heard(self, text: str | None) -> None:
        if text:
            self.state.said(text)
        self.state.set_operator(operator_state(self.operator))

    def watch(self, run: Run, measured: Measured | None) -> None:
        """The runner's watch hook: the run starting (its recorded trials, on a resume), then each attempt."""
        if measured is None:
            names = {kind: choice.info.name for kind, choice in run.plan.choices.items()}
            self.state.begin(run.plan.budget, names, {p.name: p.unit for p in run.gait.parameters})
            self.state.replace([(m.event, m.telemetry) for m in run.recorded])   # every attempt, not only trials
        else:
            self.state.add(measured.event, measured.telemetry)
        status = run.status()
        self.state.timing(status.elapsed_s, status.eta_s)

    def samples(self, event: TrialEvent, t: np.ndarray, counts: np.ndarray) -> None:
        """The runner's live sample hook: the running attempt's newest encoder samples."""
        self.state.samples(event, t, counts)

    def told(self, run: Run) -> None:
        """The runner's hook after each tell: the optimiser's recommendation now, with its walk."""
        found = run.recommendation_now()
        if found is None:
            return
        rec, physical = found
        self.state.recommended({"after": len(run.optimiser.history), "estimate": rec.estimate, "basis": rec.basis,
                                "physical": physical, "units": {p.name: p.unit for p in run.gait.parameters},
                                "legs": leg_walk(run, rec.policy)})

    def finished(self, summary: RunSummary | None) -> None:
        """The run ended: how, and its recommendation in physical units."""
        if summary is None:
            self.state.end("stopped", None)
            return
        rec = summary.recommendation
        recommendation = None if rec is None else {
            "estimate": rec.estimate, "basis": rec.basis, "physical": summary.physical, "units": summary.units}
        self.state.end(f"stopped: {summary.stopped}" if summary.stopped and rec is None else "finished",
                       recommendation)
