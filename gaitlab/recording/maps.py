"""The record of a behaviour-performance map (``gaitlab repertoire``): ``repertoire.mcap``.

JSON messages with JSON Schemas, like a run's record, on two channels:

- ``/repertoire/batch``: one message per batch MAP-Elites asked for, written (and flushed) as
  soon as the batch is evaluated: every policy with its fitness, descriptors and the value of
  each world. A resume replays these into a fresh MAP-Elites, so nothing evaluated is lost;
- ``/repertoire/elite``: one message per elite of the finished map, written at the end, then the
  ``repertoire.done`` metadata record that marks the map finished.

Metadata records hold the versions, the resolved config, the plugins, the gait's parameters, the
robot's facts and the map's grid (``repertoire``). The file is read with the tolerant walk of
:mod:`.scan`, so a file cut off by a kill is read up to its last whole chunk.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import orjson
from mcap.records import Channel, Metadata
from mcap.writer import CompressionType, Writer

from gaitlab.errors import RecordError
from gaitlab.recording.scan import Damage, NotMcap, messages, metadata_crc, metadata_intact, walk
from gaitlab.recording.writer import PROFILE, create, finish, write_error
from gaitlab.runfolder import MAP_RECORD as MAP_RECORD  # its home: the run folders know a map is not a run
from gaitlab.schema import DecodeError, decode, doc, encode, json_schema

BATCH_TOPIC, ELITE_TOPIC = "/repertoire/batch", "/repertoire/elite"
#: the metadata record written after the elites: the map is finished (a file closed early is not)
DONE_METADATA = "repertoire.done"
#: what a reader of the file finds in the ``gaitlab`` metadata record's ``kind``
KIND = "repertoire"


@dataclass
class BatchMessage:
    """One batch of policies MAP-Elites asked for, each scored in every world."""

    number: int = doc("the batch's number, from 1")
    policies: list[list[float]] = doc("each policy in the unit cube")
    fitness: list[float] = doc("each policy's fitness: the mean of its worlds' values")
    descriptors: list[list[float]] = doc("each policy's behaviour descriptors (mean over the worlds it was measured in)")
    worlds: list[list[float]] = doc("worlds[i][k]: policy i's value in world k (a penalty when not ok)")
    outcomes: list[list[str]] = doc("outcomes[i][k]: the trial outcome of policy i in world k")
    elapsed_s: float = doc("wall time of the whole build when this batch was written, s")


@dataclass
class EliteMessage:
    """One cell of the finished map: its best policy."""

    cell: list[int] = doc("the cell's index along each descriptor")
    policy: list[float] = doc("the elite's policy in the unit cube")
    fitness: float = doc("its fitness: the mean over the worlds")
    descriptors: list[float] = doc("its behaviour descriptors")
    worlds: list[float] = doc("its value in each world")


def map_schemas() -> dict[str, dict[str, Any]]:
    """The JSON Schema of each message type of a map's record, by schema name."""
    return {"gaitlab.RepertoireBatch": json_schema(BatchMessage, "gaitlab.RepertoireBatch"),
            "gaitlab.RepertoireElite": json_schema(EliteMessage, "gaitlab.RepertoireElite")}


_SCHEMA_OF = {BATCH_TOPIC: "gaitlab.RepertoireBatch", ELITE_TOPIC: "gaitlab.RepertoireElite"}


class MapRecorder:
    """Writes a map's record; a context manager, so the file is always finished."""

    def __init__(self, path: str | os.PathLike[str], metadata: dict[str, dict[str, str]]):
        self.path = Path(path)
        self._stream: IO[bytes] = create(self.path)
        self._writer = Writer(self._stream, compression=CompressionType.LZ4)
        self._guard(lambda: self._writer.start(profile=PROFILE, library="gaitlab"))
        self._channels = {topic: self._channel(topic) for topic in _SCHEMA_OF}
        for name, data in metadata.items():
            self._metadata(name, {k: str(v) for k, v in data.items()})
        self._clock_ns = time.time_ns()
        self._flush()

    def _channel(self, topic: str) -> int:
        name = _SCHEMA_OF[topic]
        schema = self._writer.register_schema(name=name, encoding="jsonschema",
                                              data=json.dumps(map_schemas()[name]).encode())
        return int(self._writer.register_channel(topic=topic, message_encoding="json", schema_id=schema))

    def write_batch(self, batch: BatchMessage) -> None:
        """Write one evaluated batch and flush it to disk, so a kill after this loses none of it."""
        self._message(BATCH_TOPIC, batch)
        self._flush()

    def write_elites(self, elites: list[EliteMessage], batches: int) -> None:
        """Write the finished map, one message per elite, then the mark that it is finished."""
        for elite in elites:
            self._message(ELITE_TOPIC, elite)
        self._flush()
        self._metadata(DONE_METADATA, {"batches": str(batches), "elites": str(len(elites))})
        self._flush()

    def close(self) -> None:
        """Write the summary and footer so the file is a complete, indexed MCAP."""
        finish(self._writer, self._stream, self._guard)

    def __enter__(self) -> MapRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _message(self, topic: str, message: Any) -> None:
        self._clock_ns = max(time.time_ns(), self._clock_ns + 1)
        data = orjson.dumps(encode(message))
        self._guard(lambda: self._writer.add_message(self._channels[topic], log_time=self._clock_ns,
                                                     data=data, publish_time=self._clock_ns))

    def _metadata(self, name: str, entries: dict[str, str]) -> None:
        self._guard(lambda: self._writer.add_metadata(name, {**entries, "crc32": metadata_crc(entries)}))

    def _flush(self) -> None:
        self._guard(self._writer.flush)
        self._guard(self._stream.flush)
        self._guard(lambda: os.fsync(self._stream.fileno()))

    def _guard(self, action: Any) -> Any:
        try:
            return action()
        except OSError as exc:
            raise write_error(self.path, exc) from None


# ----------------------------------------------------------------------------- reading


@dataclass
class MapRecord:
    """What a map's record holds: its metadata, every batch, and the elites once it finished
    (``finished``: the elites and the mark after them were written; a build stopped by Ctrl-C
    closes its file properly but is not finished)."""

    path: Path
    metadata: dict[str, dict[str, str]]
    batches: list[BatchMessage] = field(default_factory=list)
    elites: list[EliteMessage] = field(default_factory=list)
    finished: bool = False
    #: what the reading could not read, and why (empty for a file as gaitlab wrote it)
    damage: list[str] = field(default_factory=list)

    @property
    def config_yaml(self) -> str:
        return self.metadata.get("config", {}).get("yaml", "")

    @property
    def whole_batches(self) -> list[BatchMessage]:
        """The batches 1..k before the first one damage took: what a fresh MAP-Elites can be told
        again in order (each later batch was asked by emitters told the missing one)."""
        whole = []
        for number, batch in enumerate(self.batches, start=1):
            if batch.number != number:
                break
            whole.append(batch)
        return whole

    @property
    def elites_whole(self) -> bool:
        """Whether the finished map's elites all read (the mark after them counts them)."""
        written = self.metadata.get(DONE_METADATA, {}).get("elites", "")
        return self.finished and written.isdigit() and int(written) == len(self.elites)

    def facts(self, name: str) -> dict[str, Any]:
        """A metadata record's entries, JSON values decoded (plain strings kept as they are)."""
        return {k: _json_or_text(v) for k, v in self.metadata.get(name, {}).items() if k != "crc32"}


def read_map(path: str | os.PathLike[str]) -> MapRecord:
    """Read a map's record, finished or cut off by a kill (up to its last whole chunk)."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise RecordError(f"cannot read {path}: {exc.strerror}; give a repertoire's run folder or its "
                          f"{MAP_RECORD}") from None
    try:
        items = list(walk(data))
    except NotMcap:
        raise RecordError(f"{path} is not an MCAP file; give a repertoire's run folder or its {MAP_RECORD}") from None
    record = MapRecord(path, {})
    topics: dict[int, str] = {}
    for item in items:
        if isinstance(item, Damage):
            record.damage.append(f"{item.length} bytes at offset {item.offset} unreadable ({item.why})")
        else:
            _take(record, item, topics)
    if record.metadata.get("gaitlab", {}).get("kind") != KIND:
        raise RecordError(f"{path} is not a repertoire's record (a run's trials.mcap?); build one with "
                          f"`gaitlab repertoire`")
    return record


def _take(record: MapRecord, item: Any, topics: dict[int, str]) -> None:
    if isinstance(item.record, Metadata):
        if metadata_intact(dict(item.record.metadata)) is not False:
            record.metadata[item.record.name] = dict(item.record.metadata)
            record.finished = record.finished or item.record.name == DONE_METADATA
        return
    for channel in [item.record, *item.inner]:
        if isinstance(channel, Channel):
            topics[channel.id] = channel.topic
    for message in messages(item):
        _message(record, topics.get(message.channel_id, ""), message.data)


def _message(record: MapRecord, topic: str, data: bytes) -> None:
    try:
        payload = orjson.loads(data)
        if topic == BATCH_TOPIC:
            record.batches.append(decode(BatchMessage, payload, topic))
        elif topic == ELITE_TOPIC:
            record.elites.append(decode(EliteMessage, payload, topic))
    except (orjson.JSONDecodeError, DecodeError) as exc:
        raise RecordError(f"{record.path}: a {topic} message is unreadable ({exc}); the file was changed "
                          f"after gaitlab wrote it") from None


def _json_or_text(value: str) -> Any:
    try:
        return json.loads(value)
    except ValueError:
        return value
