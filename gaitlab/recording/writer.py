"""Writing a run's record: one chunk per event, flushed before the next attempt starts.

Each chunk holds one event and its telemetry: the previous chunk's event repeated (``/echo``),
the ``/command``, ``/encoder`` and ``/signal/...`` messages, then the event on its kind's topic.
A chunk carries a CRC, so a damaged one is found on reading; the echo means a damaged chunk
loses only its own telemetry, never the decision of a trial that came before the next one.
Channels are registered in the chunk that first uses them, and after that chunk a
``gaitlab.channels`` metadata record repeats which topic each new channel id is, so the chunks
after a damaged one can still be read. Every metadata record carries a ``crc32`` of its other
entries, and the config is written twice (``config``, ``config.copy``).

The file is fsynced at most once a second, so a power cut loses at most that; SIGKILL loses
nothing that was flushed.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import shutil
import time
from pathlib import Path
from collections.abc import Callable
from typing import IO, Any

import orjson
from mcap.writer import CompressionType, Writer

from gaitlab.contracts import Motion, Telemetry
from gaitlab.errors import RecordError
from gaitlab.events import TrialEvent
from gaitlab.recording.messages import (ECHO_TOPIC, EVENT_TOPICS, RECOMMENDATION_TOPIC, RecommendationMessage,
                                        schema_name, schemas, telemetry_messages)
from gaitlab.recording.samples import sample_messages
from gaitlab.recording.scan import metadata_crc
from gaitlab.schema import encode

PROFILE = "gaitlab"
#: the record format: 2 since the trial event (1: TrialRecord messages, read and converted)
FORMAT = "2"
FSYNC_INTERVAL_S = 1.0
CHANNELS_METADATA = "gaitlab.channels"
#: no size ends a chunk, only write()'s flush: a long trial's per-sample topics (a 15 s trial on
#: robot=mujoco writes megabytes of them) would otherwise split its chunk, and the reader, which
#: takes an event's telemetry from the event's own chunk, would find none
CHUNK_SIZE = 1 << 62
CONFIG_COPY = "config.copy"


class Recorder:
    """Writes one record; use it as a context manager so the file is always finished."""

    def __init__(self, path: str | os.PathLike[str], metadata: dict[str, dict[str, str]]):
        self.path = Path(path)
        self._stream: IO[bytes] = create(self.path)
        self._start(metadata)

    @classmethod
    def into(cls, path: Path, target: Path, metadata: dict[str, dict[str, str]]) -> Recorder:
        """A recorder writing ``path`` that will be known as ``target`` (a resume's partial copy)."""
        recorder = cls(path, metadata)
        recorder.path = target
        return recorder

    def _start(self, metadata: dict[str, dict[str, str]]) -> None:
        self._writer = Writer(self._stream, chunk_size=CHUNK_SIZE, compression=CompressionType.LZ4)
        self._guard(lambda: self._writer.start(profile=PROFILE, library="gaitlab"))
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._new_channels: dict[str, str] = {}
        self._clock_ns = 0
        self._last_sync = time.monotonic()
        self._previous: TrialEvent | None = None
        self._finished_run = False
        # per-sample topics for Foxglove, when the run's metadata asks for them (``foxglove.samples``)
        self.samples = metadata.get("gaitlab", {}).get("samples") == "true"
        self._motion = _motion_of(metadata) if self.samples else None  # the legs the scene draws
        metadata = dict(metadata)
        if "config" in metadata:
            metadata[CONFIG_COPY] = metadata["config"]
        for name, data in metadata.items():
            self._add_metadata(name, {k: str(v) for k, v in data.items()})
        self._flush()
        self._sync()
        self.events_written = 0

    # ------------------------------------------------------------------ writing

    def write(self, event: TrialEvent, telemetry: Telemetry) -> None:
        """Write one event (the previous one's echo, its telemetry, then the event) and flush it to disk."""
        start_ns = max(int(event.started_at * 1e9), self._clock_ns + 1)
        if self._previous is not None:
            self._message(ECHO_TOPIC, start_ns, encode(self._previous))
        for topic, message in telemetry_messages(event, telemetry):
            self._message(topic, start_ns, message)
        last_ns = start_ns
        for topic, log_ns, message in sample_messages(event, telemetry, start_ns, self._motion) if self.samples else ():
            self._message(topic, log_ns, message)
            last_ns = max(last_ns, log_ns)
        end_ns = start_ns + int(event.robot_s * 1e9)
        self._message(EVENT_TOPICS[event.kind], end_ns, encode(event))
        self._clock_ns = max(self._clock_ns, end_ns, last_ns)
        self._flush()
        self._maybe_sync()
        self._previous = event
        self.events_written += 1

    def write_recommendation(self, message: RecommendationMessage) -> None:
        self._finished_run = True   # the run's last message: nothing is left to resume
        self._clock_ns += 1
        self._message(RECOMMENDATION_TOPIC, self._clock_ns, encode(message))
        self._flush()

    def close(self) -> None:
        """Write the summary and footer so the file is a complete, indexed MCAP; a record deleted
        or replaced under the run (its open file is no longer the one at its path) is written
        out again, so no trial is lost, and said so (RecordError)."""
        kept = os.dup(self._stream.fileno()) if self._moved() else None
        try:
            finish(self._writer, self._stream, self._guard)
        finally:
            if kept is not None:
                self._write_out_again(kept)

    def _moved(self) -> bool:
        if self._stream.closed:
            return False
        try:
            there = os.stat(self.path)
        except FileNotFoundError:
            return True
        ours = os.fstat(self._stream.fileno())
        return (there.st_dev, there.st_ino) != (ours.st_dev, ours.st_ino)

    def _write_out_again(self, fd: int) -> None:
        """Copy the run's own record (still open as ``fd``) back to its path, or beside the file
        that replaced it; then say where it is."""
        try:
            data = _read_all(fd)
        finally:
            os.close(fd)
        gone = not os.path.lexists(self.path)
        target = self.path if gone else self.path.with_name(f"{self.path.name}.recovered-{time.strftime('%Y%m%d-%H%M%S')}")
        with open(target, "xb") as out:
            out.write(data)
            out.flush()
            os.fsync(out.fileno())
        if gone:
            then = "" if self._finished_run else f" (`gaitlab resume {self.path.parent}` goes on from it)"
            raise RecordError(f"the record {self.path} was deleted while the run wrote it; it is written there again "
                              f"with every trial{' and the recommendation' if self._finished_run else ''}{then}")
        raise RecordError(f"the record {self.path} was replaced by another file while the run wrote it; the run's own "
                          f"record, with every trial, is {target}")

    def abandon(self) -> None:
        """Close the file without finishing it (it is about to be deleted)."""
        with contextlib.suppress(OSError):
            self._stream.close()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ internals

    def _message(self, topic: str, log_ns: int, message: Any) -> None:
        channel = self._channels.get(topic) or self._register(topic)
        data = orjson.dumps(message, option=orjson.OPT_SERIALIZE_NUMPY)
        self._guard(lambda: self._writer.add_message(channel, log_time=log_ns, data=data,
                                                     publish_time=time.time_ns()))

    def _register(self, topic: str) -> int:
        name = schema_name(topic)
        if name not in self._schemas:
            data = json.dumps(schemas()[name]).encode()
            self._schemas[name] = self._writer.register_schema(name=name, encoding="jsonschema", data=data)
        self._channels[topic] = self._writer.register_channel(topic=topic, message_encoding="json",
                                                              schema_id=self._schemas[name])
        self._new_channels[str(self._channels[topic])] = topic
        return self._channels[topic]

    def _flush(self) -> None:
        self._guard(self._writer.flush)
        if self._new_channels:  # after the chunk that registered them, so the ids are known if it is lost
            self._add_metadata(CHANNELS_METADATA, self._new_channels)
            self._new_channels = {}
            self._guard(self._stream.flush)

    def _add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._guard(lambda: self._writer.add_metadata(name, {**data, "crc32": metadata_crc(data)}))

    def _maybe_sync(self) -> None:
        if time.monotonic() - self._last_sync >= FSYNC_INTERVAL_S:
            self._sync()

    def _sync(self) -> None:
        self._guard(lambda: os.fsync(self._stream.fileno()))
        self._last_sync = time.monotonic()

    def _guard(self, action: Any) -> Any:
        try:
            return action()
        except OSError as exc:
            raise write_error(self.path, exc) from None


def _read_all(fd: int) -> bytes:
    """Everything in the file open as ``fd``, from its start (its own offset left alone)."""
    parts: list[bytes] = []
    offset = 0
    while True:
        part = os.pread(fd, 1 << 20, offset)
        if not part:
            return b"".join(parts)
        parts.append(part)
        offset += len(part)


def finish(writer: Writer, stream: IO[bytes], guard: Callable[[Callable[[], Any]], Any]) -> None:
    """Write the summary and footer, flush and fsync; the stream is closed however that goes."""
    if stream.closed:
        return
    try:
        guard(writer.finish)
        guard(stream.flush)
        guard(lambda: os.fsync(stream.fileno()))
    finally:
        with contextlib.suppress(OSError):  # a full disk fails the close too; the error is raised above
            stream.close()


def create(path: Path) -> IO[bytes]:
    """A new file at ``path``, never one that exists."""
    try:
        return open(path, "x+b")   # readable too: a record deleted under the run is read back from its file
    except FileExistsError:
        raise RecordError(f"record {path} already exists; choose a new run folder "
                          f"(hydra.run.dir=...) so no recorded trial is overwritten") from None
    except OSError as exc:
        raise RecordError(f"cannot create record {path}: {exc.strerror}; choose a run folder you can write "
                          f"(hydra.run.dir=...)") from None


def write_error(path: Path, exc: OSError) -> RecordError:
    if exc.errno == errno.ENOSPC:
        return RecordError(f"the disk holding {path} is full; every trial before this one is in the record: "
                           f"free some space, then `gaitlab resume {path.parent}` continues the run")
    return RecordError(f"cannot write record {path}: {exc.strerror or exc}; the trials before this one are in "
                       f"the record, and `gaitlab resume {path.parent}` continues once it can be written")


def sync_folder(folder: Path) -> None:
    """fsync a folder, so a rename in it survives a power cut (where the OS allows it)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _motion_of(metadata: dict[str, dict[str, str]]) -> Motion | None:
    """The robot's geometry as its metadata records it (``robot/gaitlab.motion``), or None."""
    text = metadata.get("robot", {}).get("gaitlab.motion")
    data = json.loads(text) if text else None
    return Motion.from_json(data) if isinstance(data, dict) else None


def keep_damaged_original(path: Path) -> Path:
    """A damaged record, kept beside it under a new name (a hard link where possible) before a
    resume replaces it with what reads of it."""
    kept = path.with_name(f"{path.name}.damaged-{time.strftime('%Y%m%d-%H%M%S')}")
    try:
        os.link(path, kept)
    except OSError:
        shutil.copy2(path, kept)
    return kept
