"""A run's folder: where its record is, and the lock that gives it to one process at a time.

Two processes driving one run would interleave two robots' trials into one record (or one
robot's commands from two hosts), and a resume that copies the record under a live run loses
the trials the live run writes meanwhile. So a run, a resume and a play each hold the lock of
the folder they write while they write it: an ``flock`` on ``FOLDER/.gaitlab.lock``, released by
the operating system however the process ends (SIGKILL and power cuts included). A second
process is refused with one line naming the process that holds the folder.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import shlex
import shutil
import sys
import time
from collections.abc import Iterator
from pathlib import Path

from gaitlab.errors import ConfigError, GaitlabError, RecordError

DEFAULT_RECORD = "trials.mcap"
MAP_RECORD = "repertoire.mcap"   # a map's record (gaitlab.recording.maps writes it): no run's
MAP_COMMAND = "repertoire"       # the command that builds maps, and the Hydra job name of its folders
LOCK_NAME = ".gaitlab.lock"
SWEEP_CONFIG = "multirun.yaml"   # Hydra writes it in a sweep's folder


class FolderBusyError(ConfigError):
    """Another gaitlab process is running, resuming or playing into this folder."""


def find_record(run: str | Path) -> Path:
    """The record of a run folder (or the record itself, when given a file)."""
    run = Path(run)
    if run.is_file():
        return run
    if not run.is_dir():
        raise ConfigError(f"{run} is neither a run folder nor a record; give a run's folder (outputs/DATE/TIME)")
    path = run / record_name(run)
    if not path.is_file():
        if (run / MAP_RECORD).is_file():   # a `gaitlab repertoire` folder: Hydra's config, a map, no trials
            raise RecordError(f"{run} is a map ({MAP_RECORD}), not a run; a run adapts from it with "
                              f"optimiser=ite optimiser.repertoire={run}, and `gaitlab report {run}` draws it")
        if (run / ".hydra").is_dir() and _subcommand(run) == [MAP_COMMAND]:   # a map killed before its record
            raise RecordError(f"{run} holds no {MAP_RECORD}: its map stopped before it recorded a batch, so nothing "
                              f"is lost and there is nothing to resume; start it again: {_started_with(run)}")
        if (run / ".hydra").is_dir():   # Hydra wrote the run's config, then the run was stopped: killed, a power cut
            raise RecordError(f"{run} holds no {path.name}: its run stopped before it recorded a trial, so nothing "
                              f"is lost and there is nothing to resume; start it again: {_started_with(run)}")
        if (run / SWEEP_CONFIG).is_file():   # a sweep's folder: its jobs are the runs
            raise RecordError(f"{run} is a sweep ({SWEEP_CONFIG}), not a run; give its jobs' folders, e.g. "
                              f"{','.join(str(job.parent) for job in run_records(run)[:2]) or run / '0'}")
        raise RecordError(f"{run} holds no {path.name}; give the folder of a gaitlab run")
    return path


def _started_with(run: Path) -> str:
    """The command that starts the run of ``run`` again, from the overrides Hydra saved for it
    (in words when they were not all written: the run may have been killed while Hydra wrote them)."""
    import yaml

    saved = run / ".hydra" / "overrides.yaml"
    try:
        overrides = yaml.safe_load(saved.read_text(errors="replace")) if saved.is_file() else None
    except yaml.YAMLError:
        overrides = None
    if not isinstance(overrides, list):   # an empty file too: a list is written whole, "[]" when empty
        return f"give its command again with hydra.run.dir={run}"
    kept = [str(o) for o in overrides if not str(o).startswith("hydra.run.dir=")]
    words = ["gaitlab", *_subcommand(run), *kept, f"hydra.run.dir={run}"]
    return " ".join(shlex.quote(word) for word in words)   # pasted into a shell


def _subcommand(run: Path) -> list[str]:
    """The command that made the folder's Hydra job, when it is not a run: Hydra's job name
    (``gaitlab repertoire`` names its jobs ``repertoire``; a run's is ``gaitlab``)."""
    import yaml

    try:
        saved = yaml.safe_load((run / ".hydra" / "hydra.yaml").read_text(errors="replace"))
        name = saved["hydra"]["job"]["name"]
    except (OSError, yaml.YAMLError, TypeError, KeyError):
        return []
    return [MAP_COMMAND] if name == MAP_COMMAND else []


def run_records(folder: Path, depth: int = 32) -> list[Path]:
    """The records under ``folder``: its own (a run folder, or a record given itself), else each
    job's of a sweep, however deep ``hydra.sweep.subdir`` put them, each by the name its run's
    config gives (``record=``). A job folder is one with a record and Hydra's ``.hydra/`` (or
    any record folder just below ``folder``); nothing below a job folder is another job (its
    plays, its report's judge runs)."""
    if folder.is_file():
        return [folder]
    if (folder / record_name(folder)).is_file():
        return [folder / record_name(folder)]
    found: list[Path] = []

    def walk(at: Path, level: int) -> None:
        for child in sorted(at.iterdir()) if at.is_dir() else []:
            if not child.is_dir() or child.is_symlink() or child.name.startswith("."):
                continue
            record = child / record_name(child)
            if record.is_file() and (level == 1 or (child / ".hydra").is_dir()):
                found.append(record)
            elif level < depth:
                walk(child, level + 1)

    walk(folder, 1)
    return found


def record_name(folder: Path) -> str:
    """The record's file name, from the run's saved Hydra config (``record=...``) if it set one."""
    saved = folder / ".hydra" / "config.yaml"
    if not saved.is_file():
        return DEFAULT_RECORD
    for line in saved.read_text(errors="replace").splitlines():
        if line.startswith("record:"):
            name = line.split(":", 1)[1].strip().strip("'\"") or DEFAULT_RECORD
            check_record_name(name, f"{saved} says record: {name}")
            return name
    return DEFAULT_RECORD


def check_record_name(name: str, where: str = "") -> None:
    """A record is a plain file name inside its run folder, never a path out of it."""
    if not name or name != Path(name).name or name in (".", "..") or name.startswith("."):
        raise ConfigError(f"{where or 'record=' + name}: a record is a file name inside the run folder "
                          f"(e.g. record=trials.mcap), not a path")


@contextlib.contextmanager
def locked(folder: Path, doing: str) -> Iterator[None]:
    """Hold ``folder``'s lock while the block runs; FolderBusyError if another process holds it.
    The folders it makes for that (``folder`` and missing parents) go again if nothing was written
    in them: a command refused before it wrote (a play whose robot would not connect) leaves none."""
    made = [p for p in (folder, *folder.parents) if not p.exists()]   # deepest first
    folder.mkdir(parents=True, exist_ok=True)
    try:
        fd = _acquire(folder / LOCK_NAME, doing)
        try:
            yield
        finally:
            with contextlib.suppress(OSError):
                os.unlink(folder / LOCK_NAME)  # while held: the next process makes a fresh file
            os.close(fd)
    finally:
        for empty in made:
            with contextlib.suppress(OSError):
                empty.rmdir()   # only if empty


def holder(folder: Path) -> str | None:
    """Who holds ``folder``'s lock (None: no process does), without taking it."""
    try:
        fd = os.open(folder / LOCK_NAME, os.O_RDONLY)
    except OSError:
        return None   # no lock file: no process ever held it, or the last one let it go
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        return None
    except BlockingIOError:
        return os.read(fd, 400).decode(errors="replace").strip() or "another process"
    finally:
        os.close(fd)   # and with it the shared lock, if it was taken


def _acquire(path: Path, doing: str) -> int:
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise RecordError(f"cannot make the lock {path} ({exc.strerror}); free space on its disk or fix its "
                              f"permissions, then run again (every recorded trial is kept)") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 400).decode(errors="replace").strip() or "another process"
            os.close(fd)
            raise FolderBusyError(f"{path.parent} is in use by {holder}; wait for it to finish or stop it "
                                  f"first, so one process drives one run") from None
        if _same_file(fd, path):  # not a file the holder unlinked just before we locked it
            break
        os.close(fd)
    with contextlib.suppress(OSError):   # a full disk: the lock holds all the same, without its note
        os.ftruncate(fd, 0)
        os.write(fd, f"gaitlab process {os.getpid()} ({doing}, since {time.strftime('%H:%M:%S')})".encode())
    return fd


def _same_file(fd: int, path: Path) -> bool:
    try:
        return os.fstat(fd).st_ino == os.stat(path).st_ino
    except FileNotFoundError:
        return False


@contextlib.contextmanager
def refusals_leave_no_config(folder: Path, record: str, config_subdir: str | None) -> Iterator[None]:
    """A run refused before it recorded anything takes the config Hydra wrote for it along
    (``.hydra/``), so the same command, mended, can use the same folder; the log stays. Entered
    with the folder's lock held: the config is this process's own."""
    try:
        yield
    except GaitlabError:
        if config_subdir and not os.path.lexists(folder / record):
            shutil.rmtree(folder / config_subdir, ignore_errors=True)
        raise


#: the words the command was given, its subcommand included (Hydra is handed the overrides alone)
_given: list[str] | None = None


def remember_command(words: list[str]) -> None:
    """Keep the command's words for :func:`command_line`, before Hydra gets ``sys.argv``."""
    global _given
    _given = list(words)


def command_line() -> str:
    """How this process was started, for the lock's note (``gaitlab resume RUN``)."""
    words = sys.argv[1:] if _given is None else _given
    return " ".join(["gaitlab", *words])[:200]
