"""``gaitlab serve RUN|MULTIRUN``: the live page of recorded runs, and of runs still being written.

The records are read with the recording reader (which reads a file still being written up to
its last whole chunk) and read again when they change, so a page opened on a run in progress in
another process follows it. A sweep's folder shows each job and the optimiser x gait grid; job
folders that appear later are picked up. A recorded run takes no actions: the buttons act only
on a run in the same process (``web.enabled=true``).
"""

from __future__ import annotations

import json
import logging
import shlex
import threading
import time
from pathlib import Path
from typing import Any

from gaitlab.errors import CommandParser, ConfigError, GaitlabError
from gaitlab.recording import Record, read_record
from gaitlab.runfolder import DEFAULT_RECORD, MAP_RECORD, run_records
from gaitlab.web.state import JobState

LOG = logging.getLogger("gaitlab")
#: a record is looked at again at most this often (s)
REREAD_S = 0.5


class Followed:
    """The records under a run or sweep folder, each a job of the page, read again when they change."""

    def __init__(self, folder: Path):
        self.folder = folder
        self.jobs: dict[Path, JobState] = {}
        self.seen: dict[Path, tuple[int, int]] = {}
        self.lock = threading.Lock()
        self.last = 0.0
        self.page: Any = None

    def records(self) -> list[Path]:
        return run_records(self.folder)

    def refresh(self) -> None:
        """Read again every record that changed since it was last read (at most every REREAD_S)."""
        with self.lock:
            if time.monotonic() - self.last < REREAD_S:
                return
            for path in self.records():
                stat = path.stat()
                if self.seen.get(path) == (stat.st_size, stat.st_mtime_ns):
                    continue
                self.seen[path] = (stat.st_size, stat.st_mtime_ns)
                self._read(path)
            self.last = time.monotonic()

    def _read(self, path: Path) -> None:
        try:
            record = read_record(path)
        except GaitlabError as exc:
            LOG.warning("gaitlab serve: %s", exc)
            return
        job = self.jobs.get(path)
        if job is None:
            label = path.parent.name if path.parent != self.folder else str(path.parent)
            job = self.jobs[path] = JobState(label, str(path.parent))
            if self.page is not None:
                self.page.add_job(job)
        fill(job, record)


def fill(job: JobState, record: Record) -> None:
    """A job's state from its record: the plugins, budget and units from its metadata, every event."""
    meta = record.metadata
    names = {kind: text.split(" (")[0] for kind, text in meta.get("plugins", {}).items()}
    try:
        parameters = json.loads(meta.get("gait", {}).get("parameters", "[]"))
        budget = int(meta.get("gaitlab", {}).get("budget", "0"))
    except ValueError:
        parameters, budget = [], 0
    job.begin(budget, names, {p.get("name", ""): p.get("unit", "") for p in parameters if isinstance(p, dict)})
    job.replace([(e.event, e.telemetry) for e in record.events])
    elapsed = sum(e.event.duration_s + e.event.waited_s for e in record.events)
    job.timing(elapsed, 0.0)
    rec = record.recommendation
    recommendation = None if rec is None else {
        "estimate": rec.estimate, "basis": rec.basis, "physical": rec.physical, "units": job.units}
    state = "finished" if rec is not None else ("recorded (stopped)" if record.complete else "being written")
    job.end(state, recommendation)


def refuse_a_map(folder: Path) -> None:
    """A map's folder (``gaitlab repertoire``) holds evaluations, not trials: the page cannot draw
    it, so say what it is and which command draws it, rather than that it holds no run."""
    from gaitlab.repertoire.build import is_map_folder

    if is_map_folder(folder):
        raise ConfigError(f"{folder} is a behaviour-performance map ({MAP_RECORD}, from `gaitlab repertoire`), "
                          f"not a run; the live page shows runs and sweeps: `gaitlab report {shlex.quote(str(folder))}` "
                          f"draws the map (map.png)")


def main(argv: list[str]) -> int:
    from gaitlab.web.live import announce
    from gaitlab.web.server import Page

    parser = CommandParser(prog="gaitlab serve", description="Serve the live page of a recorded run or sweep "
                     "(also one still being written), until Ctrl-C.")
    parser.add_argument("run", help="a run's folder (or its trials.mcap), or a multirun's folder")
    parser.add_argument("--host", default="127.0.0.1", help="address to listen on (0.0.0.0 needs the printed token)")
    parser.add_argument("--port", type=int, default=8765, help="port to listen on (0: any free port)")
    args = parser.parse_args(argv)
    folder = Path(args.run)
    followed = Followed(folder)
    if not folder.exists():
        raise ConfigError(f"{folder} does not exist; give a run's folder (outputs/DATE/TIME) or a multirun's")
    refuse_a_map(folder)
    if not followed.records():
        raise ConfigError(f"{folder} holds no {DEFAULT_RECORD} (nor do its job folders); give a run's or a "
                          f"multirun's folder")
    page = Page(args.host, args.port, refresh=followed.refresh)
    followed.page = page
    followed.refresh()
    try:
        url = page.start()
    except OSError as exc:
        raise ConfigError(f"gaitlab serve: {exc}; give --port a free port (--port 0: any)") from None
    announce(page, url)
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        page.stop()
    return 0
