"""Reading a record back: every event that reads, whatever happened to the rest of the file.

A file cut off by a crash gives the events before the cut; a damaged chunk loses its own
telemetry, and its event is recovered from the next chunk's ``/echo``; a damaged metadata record
is skipped (the config from its copy). What was lost, and why, is in ``Record.damage``.
Records of the first format (``TrialRecord`` messages, trials numbered from 0) are converted to
events as they are read. Nothing in a record is executed: it is JSON data, each value checked
against its field's type, and a value of the wrong type is a one-line :class:`RecordError`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import orjson
from mcap.records import Channel, Chunk, Footer, Header, Metadata, Schema

from gaitlab.contracts import Telemetry
from gaitlab.errors import RecordError
from gaitlab.events import Kind, TrialEvent
from gaitlab.recording import legacy
from gaitlab.recording.messages import (ECHO_TOPIC, EVENT_TOPICS, RECOMMENDATION_TOPIC, RecommendationMessage,
                                        TelemetryParts, assemble)
from gaitlab.recording.scan import Damage, NotMcap, Scanned, messages, metadata_intact, walk
from gaitlab.recording.writer import CHANNELS_METADATA, CONFIG_COPY, PROFILE
from gaitlab.schema import DecodeError, decode

_KIND_OF_TOPIC = {topic: kind for kind, topic in EVENT_TOPICS.items()}


@dataclass
class RecordedEvent:
    """An event read back, with its telemetry (empty when its chunk was lost: ``recovered``)."""

    event: TrialEvent
    telemetry: Telemetry
    recovered: bool = False


@dataclass
class Record:
    """Everything read back from a record."""

    path: Path
    events: list[RecordedEvent]
    metadata: dict[str, dict[str, str]]
    recommendation: RecommendationMessage | None
    complete: bool
    cut: str = ""
    damage: list[str] = field(default_factory=list)
    format: str = "2"

    def of_kind(self, kind: Kind) -> list[RecordedEvent]:
        return [e for e in self.events if e.event.kind is kind]

    @property
    def trials(self) -> list[RecordedEvent]:
        """The closed trials, in order."""
        return self.of_kind(Kind.TRIAL)

    @property
    def attempts(self) -> list[RecordedEvent]:
        return self.of_kind(Kind.ATTEMPT)

    @property
    def retests(self) -> list[RecordedEvent]:
        return self.of_kind(Kind.RETEST)

    @property
    def plays(self) -> list[RecordedEvent]:
        return self.of_kind(Kind.PLAY)

    @property
    def problem(self) -> str:
        """What is wrong with the file, in one line ('' when nothing is)."""
        return "; ".join([*self.damage, *([self.cut] if self.cut else [])])

    @property
    def config_yaml(self) -> str:
        text = self.metadata.get("config", {}).get("yaml", "")
        return legacy.config_yaml(text) if self.format == "1" else text


def read_record(path: str | os.PathLike[str]) -> Record:
    """Read a record, finished or not, damaged or not: every event whose messages reached the disk."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise RecordError(f"cannot read record {path}: {exc.strerror}; give the path of a run's trials.mcap") from None
    try:
        items = list(walk(data))
    except NotMcap:
        raise RecordError(f"{path} is not a gaitlab MCAP record (it is not an MCAP file); "
                          f"give the path of a run's trials.mcap") from None
    try:
        return _Reading(path, items).record()
    except DecodeError as exc:
        raise RecordError(f"{path}: {exc}; the record was not written by gaitlab or was edited, so it is "
                          f"not read") from None


def read_trials(path: str | os.PathLike[str]) -> list[RecordedEvent]:
    """The closed trials of a record, in order (see :func:`read_record`)."""
    return read_record(path).trials


class _Reading:
    """One pass over a file's scanned records, building its events."""

    def __init__(self, path: Path, items: list[Scanned | Damage]):
        self.path, self.items = path, items
        self.damage: list[str] = []
        self.metadata: dict[str, dict[str, str]] = {}
        self.events: list[RecordedEvent] = []
        self.recommendation: RecommendationMessage | None = None
        self.topics = self._topics()
        self.format = "2"

    def record(self) -> Record:
        self._check_header()
        self._read_metadata()
        self.format = self._format()
        footer = False
        for item in self.items:
            if isinstance(item, Damage):
                self.damage.append(f"{item.length} bytes at offset {item.offset} unreadable ({item.why})")
            elif isinstance(item.record, Chunk):
                self._chunk(item)
            footer = footer or isinstance(getattr(item, "record", None), Footer)
        cut = "" if footer else "the file ends without its summary (the run was cut off)"
        return Record(self.path, self.events, self.metadata, self.recommendation,
                      footer and not self.damage, cut, self.damage, self.format)

    # ------------------------------------------------------------------ the file's frame

    def _check_header(self) -> None:
        headers = [i.record for i in self.items if isinstance(i, Scanned) and isinstance(i.record, Header)]
        if headers and headers[0].profile != PROFILE:
            raise RecordError(f"{self.path} was written by {headers[0].library or 'an unknown writer'} "
                              f"(profile {headers[0].profile!r}), not by gaitlab; give a run's trials.mcap")
        if not headers and not any(isinstance(i, Scanned) and isinstance(i.record, Chunk) for i in self.items):
            raise RecordError(f"{self.path} is not a gaitlab MCAP record (nothing in it reads); "
                              f"give the path of a run's trials.mcap")

    def _topics(self) -> dict[int, str]:
        """Channel id -> topic from every source in the file: chunks, the summary, the backups."""
        topics: dict[int, str] = {}
        for item in self.items:
            if not isinstance(item, Scanned):
                continue
            for record in [item.record, *item.inner]:
                if isinstance(record, Channel):
                    topics[record.id] = record.topic
                elif isinstance(record, Metadata) and record.name == CHANNELS_METADATA:
                    entries = dict(record.metadata)
                    if metadata_intact(entries):
                        topics.update({int(k): v for k, v in entries.items() if k.isdigit()})
        return topics

    def _format(self) -> str:
        """2 when the file's schemas are the trial event's, 1 for the first format's ``gaitlab.Trial``
        (read from the schemas, which every chunk that uses them repeats, not from a metadata record)."""
        names = {record.name for item in self.items if isinstance(item, Scanned)
                 for record in [item.record, *item.inner] if isinstance(record, Schema)}
        if "gaitlab.TrialEvent" in names or "gaitlab.Trial" not in names:
            return "2"
        return "1"

    def _read_metadata(self) -> None:
        for item in self.items:
            if not (isinstance(item, Scanned) and isinstance(item.record, Metadata)):
                continue
            name, entries = item.record.name, dict(item.record.metadata)
            if name == CHANNELS_METADATA:
                continue
            if metadata_intact(entries) is False:
                self.damage.append(f"metadata {name!r} at offset {item.offset} is damaged (its crc32 does not match)")
                continue
            entries.pop("crc32", None)
            self.metadata.setdefault(name, entries)
        copy = self.metadata.pop(CONFIG_COPY, None)
        if copy is not None and "config" not in self.metadata:
            self.metadata["config"] = copy

    # ------------------------------------------------------------------ chunks

    def _chunk(self, item: Scanned) -> None:
        parts = TelemetryParts()
        for message in messages(item):
            topic = self.topics.get(message.channel_id)
            if topic is None:
                self.damage.append(f"a message on channel {message.channel_id} at offset {item.offset}: "
                                   f"the channel's topic is not in the file")
                continue
            try:
                payload = orjson.loads(message.data)
            except orjson.JSONDecodeError:
                self.damage.append(f"a {topic} message at offset {item.offset} is not JSON")
                continue
            self._message(topic, payload, parts)

    def _message(self, topic: str, payload: Any, parts: TelemetryParts) -> None:
        if topic == ECHO_TOPIC:
            self._echo(payload)
        elif topic in _KIND_OF_TOPIC or (self.format == "1" and topic in legacy.TOPICS):
            event = self._event(topic, payload)
            self.events.append(RecordedEvent(event, self._telemetry(parts, event)))
        elif topic == RECOMMENDATION_TOPIC:
            self.recommendation = (legacy.recommendation(payload) if self.format == "1"
                                   else decode(RecommendationMessage, payload, "the recommendation"))
        else:
            parts.add(topic, payload)

    def _event(self, topic: str, payload: Any) -> TrialEvent:
        if self.format == "1":
            return legacy.event(topic, payload)
        event: TrialEvent = decode(TrialEvent, payload, f"the {topic} message")
        if event.kind is not _KIND_OF_TOPIC[topic]:
            raise DecodeError(f"a {topic} message says it is a {event.kind.value}")
        return event

    def _echo(self, payload: Any) -> None:
        """The previous chunk's event: kept when that chunk was lost (its telemetry went with it)."""
        event = decode(TrialEvent, payload, "the /echo message")
        last = self.events[-1].event if self.events else None
        if last is not None and _key(last) == _key(event):
            return
        self.events.append(RecordedEvent(event, assemble(TelemetryParts(), event), recovered=True))
        self.damage.append(f"the telemetry of {event.kind.value} {event.number} attempt {event.attempt} was lost "
                           f"(its chunk is damaged); its event was recovered from the next chunk")

    def _telemetry(self, parts: TelemetryParts, event: TrialEvent) -> Telemetry:
        try:
            return assemble(parts, event)
        except (ValueError, TypeError, KeyError) as exc:
            raise DecodeError(f"the telemetry of {event.label} does not fit together ({exc})") from None


def _key(event: TrialEvent) -> tuple[str, int, int]:
    return event.kind.value, event.number, event.attempt
