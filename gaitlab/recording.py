"""The one module that owns MCAP: writing a run's trials and reading them back.

A run's record is one MCAP file of JSON messages with JSON-Schema schemas (readable by the
official ``mcap`` reader and viewable in Foxglove), one channel per stream:

- ``/trial``: exactly one message per finished trial (policy, fitness and terms, outcome, what the
  optimiser was told, timings): the trial's last attempt;
- ``/attempt``: every earlier attempt of a trial, the ones its outcome policy ran again (same
  fields; a trial retried twice has two ``/attempt`` messages, then its ``/trial``);
- ``/retest``: each re-run of an incumbent policy (same fields plus ``retest``), never told;
- ``/command``: the joint angles commanded at each step of the trial (one message per trial,
  arrays over the steps, so recording costs a small, fixed share of a trial);
- ``/encoder``: the left and right encoder counts sampled during the trial;
- ``/signal/<name>``: anything else the robot measured (IMU, simulator ground truth);
  these three carry ``trial`` and belong to the next ``/trial``, ``/attempt`` or ``/retest``;
- ``/recommendation``: the optimiser's pick, written when the run ends.

The resolved config and the plugins' names and versions are MCAP metadata records.

Each trial's messages form one chunk that is flushed before the next trial starts, so a run
killed with SIGKILL keeps every finished trial, and :func:`read_trials` reads a file that was
never finished. The file is fsynced at most once a second, so a power cut loses at most that.

A resumed run continues the same file (:meth:`TrialRecorder.continuing`): an MCAP file cannot
be appended after its footer, so the finished trials are copied, message for message, into a
partial file next to the record, which then atomically replaces it and goes on taking trials.
A crash during the copy leaves the record as it was; a crash after it leaves one record with
every copied trial and the new ones. No trial is lost or recorded twice.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
import orjson
from mcap.records import Channel, Footer, Header, Message, Metadata
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from gaitlab.contracts import Signal, Telemetry
from gaitlab.errors import RecordError

PROFILE = "gaitlab"
#: the topics whose message closes a group of telemetry messages (one trial, attempt or re-test)
SUMMARY_TOPICS = ("/trial", "/attempt", "/retest")
FSYNC_INTERVAL_S = 1.0

# ----------------------------------------------------------------------------- schemas

_NUMBER_ARRAY = {"type": "array", "items": {"type": "number"}}

TRIAL_SCHEMA: dict[str, Any] = {
    "title": "gaitlab.Trial",
    "description": "One finished trial: the policy tried, what it scored and how it went.",
    "type": "object",
    "properties": {
        "index": {"type": "integer", "description": "trial number in the run, from 0"},
        "attempt": {"type": "integer", "description": "attempt of this trial, from 1"},
        "gait": {"type": "string"},
        "policy": {**_NUMBER_ARRAY, "description": "the policy in the unit cube"},
        "physical": {"type": "object", "description": "parameter name -> value in its unit",
                     "additionalProperties": {"type": "number"}},
        "fitness": {"type": "number"},
        "terms": {"type": "object", "additionalProperties": {"type": "number"}},
        "outcome": {"type": "string", "description": "ok, invalid, link_fault, aborted or suspect"},
        "reason": {"type": "string"},
        "action": {"type": "string", "description": "what the run did with it: tell, penalise, drop, retry or stop"},
        "told": {"type": ["number", "null"], "description": "the value the optimiser was told (null: not told)"},
        "note": {"type": "string", "description": "the operator's note"},
        "flags": {"type": "array", "items": {"type": "string"}, "description": "e.g. suspect: the detector's finding"},
        "retest": {"type": "object", "description": "re-tests only: of (trial index), after (trials done), repeat"},
        "best_so_far": {"type": "number", "description": "best observed fitness up to this trial"},
        "started_at": {"type": "number", "description": "Unix time the trial started, s"},
        "duration_s": {"type": "number", "description": "wall time of the trial, s"},
        "simulated_s": {"type": "number", "description": "robot time covered by the trial, s"},
        "final_counts": {"type": "array", "items": {"type": "integer"}},
        "info": {"type": "object"},
    },
    "required": ["index", "policy", "fitness", "outcome"],
}

COMMAND_SCHEMA: dict[str, Any] = {
    "title": "gaitlab.Command",
    "description": "Joint angles commanded during one trial, one entry per step.",
    "type": "object",
    "properties": {
        "trial": {"type": "integer"},
        "t_s": {**_NUMBER_ARRAY, "description": "time of each step from the trial start, s"},
        "joints": {"type": "array", "items": {"type": "string"}},
        "angles_deg": {"type": "array", "items": _NUMBER_ARRAY,
                       "description": "angles_deg[j][i]: joint j at step i, degrees"},
    },
}

ENCODER_SCHEMA: dict[str, Any] = {
    "title": "gaitlab.Encoder",
    "description": "Wheel encoder counts since the trial started (400 pulses per revolution on the platform).",
    "type": "object",
    "properties": {
        "trial": {"type": "integer"},
        "t_s": _NUMBER_ARRAY,
        "left": {"type": "array", "items": {"type": "integer"}},
        "right": {"type": "array", "items": {"type": "integer"}},
    },
}

SIGNAL_SCHEMA: dict[str, Any] = {
    "title": "gaitlab.Signal",
    "description": "A measured time series of one trial: values[k][i] is column k at t_s[i].",
    "type": "object",
    "properties": {
        "trial": {"type": "integer"},
        "t_s": _NUMBER_ARRAY,
        "columns": {"type": "array", "items": {"type": "string"}},
        "unit": {"type": "string"},
        "values": {"type": "array", "items": _NUMBER_ARRAY},
    },
}

RECOMMENDATION_SCHEMA: dict[str, Any] = {
    "title": "gaitlab.Recommendation",
    "description": "The optimiser's pick at the end of the run, and the luckiest observation.",
    "type": "object",
    "properties": {
        "policy": _NUMBER_ARRAY,
        "physical": {"type": "object"},
        "estimate": {"type": "number"},
        "basis": {"type": "string"},
        "best_observed": {"type": "object"},
        "trials": {"type": "integer"},
    },
}

# ----------------------------------------------------------------------------- records


@dataclass
class TrialRecord:
    """What ``/trial`` says about one finished trial."""

    index: int
    policy: list[float]
    physical: dict[str, float]
    gait: str
    fitness: float
    terms: dict[str, float] = field(default_factory=dict)
    outcome: str = "ok"
    reason: str = ""
    attempt: int = 1
    action: str = "tell"
    told: float | None = None
    note: str = ""
    flags: list[str] = field(default_factory=list)
    retest: dict[str, Any] = field(default_factory=dict)
    best_so_far: float = float("nan")
    started_at: float = 0.0
    duration_s: float = 0.0
    simulated_s: float = 0.0
    final_counts: list[int] = field(default_factory=list)
    info: dict[str, Any] = field(default_factory=dict)


@dataclass
class RecordedTrial:
    """A trial read back from a record: its ``/trial`` message and its telemetry."""

    record: TrialRecord
    telemetry: Telemetry


# ----------------------------------------------------------------------------- writing


class TrialRecorder:
    """Writes one run's MCAP record; use as a context manager so the file is always finished."""

    def __init__(self, path: str | os.PathLike[str], metadata: dict[str, dict[str, str]]):
        self.path = Path(path)
        self._stream: IO[bytes] = _create(self.path)
        self._start(metadata)

    @classmethod
    def continuing(cls, path: str | os.PathLike[str], keep: int, note: dict[str, str],
                   retests_upto: int | None = None) -> TrialRecorder:
        """Continue the record at ``path`` after its first ``keep`` finished trials.

        The record's metadata (plus ``note`` as the ``resume`` record) and those trials are copied
        into a partial file, which atomically replaces the record once complete; the returned
        recorder then writes the next trials into it. The earlier attempts of those trials and of
        trial ``keep`` are kept, and the re-tests made after at most ``retests_upto`` trials
        (default ``keep``); ``retests_kept`` says how many. Anything else after trial
        ``keep - 1`` (a trial cut off mid-write, an old recommendation) is left out.
        """
        path = Path(path)
        partial = path.with_name(f".{path.name}.partial")
        partial.unlink(missing_ok=True)  # left by a crash during an earlier copy; the record is intact
        recorder = cls.__new__(cls)
        recorder.path = path
        recorder._stream = _create(partial)
        try:
            recorder._copy_from(path, keep, note, keep if retests_upto is None else retests_upto)
        except BaseException:
            recorder._abandon(partial)
            raise
        os.replace(partial, path)
        _sync_folder(path.parent)
        return recorder

    def _start(self, metadata: dict[str, dict[str, str]]) -> None:
        self._writer = Writer(self._stream, compression=CompressionType.LZ4)
        self._writer.start(profile=PROFILE, library="gaitlab")
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._clock_ns = 0
        self._last_sync = time.monotonic()
        for name, data in metadata.items():
            self._writer.add_metadata(name, {k: str(v) for k, v in data.items()})
        self._writer.flush()
        self._sync()
        self.trials_written = 0
        self.retests_kept = 0  # re-tests copied from the record a resumed run continues

    def write_trial(self, record: TrialRecord, telemetry: Telemetry, topic: str = "/trial") -> None:
        """Write one trial (telemetry, then its ``/trial`` message) and flush it to disk.

        ``topic`` is ``/attempt`` for an attempt that is run again and ``/retest`` for a re-test.
        """
        if topic not in SUMMARY_TOPICS:
            raise RecordError(f"{topic} is not a trial topic; use one of {', '.join(SUMMARY_TOPICS)}")
        start_ns = self._trial_start_ns(record.started_at)
        k = record.index
        self._write("/command", COMMAND_SCHEMA, start_ns, _command_message(k, telemetry))
        self._write("/encoder", ENCODER_SCHEMA, start_ns, _encoder_message(k, telemetry))
        for name, signal in telemetry.signals.items():
            self._write(f"/signal/{name}", SIGNAL_SCHEMA, start_ns, _signal_message(k, signal))
        end_ns = start_ns + int(record.simulated_s * 1e9)
        self._write(topic, TRIAL_SCHEMA, end_ns, record)  # orjson writes dataclasses, NaN as null
        self._clock_ns = max(self._clock_ns, end_ns)
        self._writer.flush()
        self._maybe_sync()
        self.trials_written += topic == "/trial"

    def write_recommendation(self, message: dict[str, Any]) -> None:
        self._clock_ns += 1
        self._write("/recommendation", RECOMMENDATION_SCHEMA, self._clock_ns, _finite(message))
        self._writer.flush()

    def close(self) -> None:
        """Write the summary and footer so the file is a complete, indexed MCAP."""
        if self._stream.closed:
            return
        self._writer.finish()
        self._stream.flush()
        os.fsync(self._stream.fileno())
        self._stream.close()

    def _copy_from(self, source: Path, keep: int, note: dict[str, str], retests_upto: int) -> None:
        with open(source, "rb") as stream:
            metadata = {r.name: dict(r.metadata) for r in _raw_records(stream) if isinstance(r, Metadata)}
            metadata = {name: data for name, data in metadata.items() if name != "resume"}
            self._start({**metadata, "resume": note})
            stream.seek(0)
            copied, self.retests_kept = self._copy_trials(_raw_records(stream), keep, retests_upto)
        if copied != keep:
            raise RecordError(f"record {source} holds {copied} readable trials, expected {keep}; "
                              f"it changed while being continued, so it was left as it was")
        self._sync()
        self.trials_written = copied

    def _copy_trials(self, records: Iterator[Any], keep: int, retests_upto: int) -> tuple[int, int]:
        """Copy the first ``keep`` trials, the attempts before each and the re-tests made after
        at most ``retests_upto`` trials, message for message as written (bytes and times);
        return the trials and the re-tests copied.

        The attempts of trial ``keep`` (cut off and to be run again) are kept too.
        """
        topics: dict[int, str] = {}
        pending: list[tuple[str, Message]] = []
        copied = retests = 0
        for record in records:
            if isinstance(record, Channel):
                topics[record.id] = record.topic
            elif isinstance(record, Message) and _schema_of(topics.get(record.channel_id, "")):
                topic, message = topics[record.channel_id], json.loads(record.data)
                if topic not in SUMMARY_TOPICS:
                    pending.append((topic, record))
                    continue
                if self._keeps(topic, message, copied, keep, retests_upto):
                    for part_topic, part in [*pending, (topic, record)]:
                        self._write_raw(part_topic, part)
                    self._writer.flush()  # one chunk per trial, as when it was first written
                    copied += topic == "/trial"
                    retests += topic == "/retest"
                pending = []
        return copied, retests

    @staticmethod
    def _keeps(topic: str, message: dict[str, Any], copied: int, keep: int, retests_upto: int) -> bool:
        if topic == "/retest":
            return int(message.get("retest", {}).get("after", keep + 1)) <= min(copied, retests_upto)
        return int(message["index"]) == copied and (copied < keep or (topic == "/attempt" and copied == keep))

    def _write_raw(self, topic: str, message: Message) -> None:
        channel = self._channels.get(topic) or self._register(topic, _schema_of(topic))
        self._writer.add_message(channel, log_time=message.log_time, data=message.data,
                                 publish_time=message.publish_time)
        self._clock_ns = max(self._clock_ns, message.log_time)

    def _abandon(self, partial: Path) -> None:
        self._stream.close()
        partial.unlink(missing_ok=True)

    def __enter__(self) -> TrialRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ internals

    def _trial_start_ns(self, started_at: float) -> int:
        # Log times follow the wall clock on a real robot; a simulator runs faster than its
        # own clock, so trials are laid end to end on the record's timeline instead.
        return max(int(started_at * 1e9), self._clock_ns + 1)

    def _write(self, topic: str, schema: dict[str, Any], log_ns: int, message: Any) -> None:
        channel = self._channels.get(topic) or self._register(topic, schema)
        data = orjson.dumps(message, option=orjson.OPT_SERIALIZE_NUMPY)
        self._writer.add_message(channel, log_time=log_ns, data=data, publish_time=time.time_ns())

    def _register(self, topic: str, schema: dict[str, Any]) -> int:
        title = schema["title"]
        if title not in self._schemas:
            self._schemas[title] = self._writer.register_schema(
                name=title, encoding="jsonschema", data=json.dumps(schema).encode())
        self._channels[topic] = self._writer.register_channel(
            topic=topic, message_encoding="json", schema_id=self._schemas[title])
        return self._channels[topic]

    def _maybe_sync(self) -> None:
        if time.monotonic() - self._last_sync >= FSYNC_INTERVAL_S:
            self._sync()

    def _sync(self) -> None:
        os.fsync(self._stream.fileno())
        self._last_sync = time.monotonic()


def _create(path: Path) -> IO[bytes]:
    try:
        return open(path, "xb")
    except FileExistsError:
        raise RecordError(f"record {path} already exists; choose a new run folder "
                          f"(hydra.run.dir=...) so no recorded trial is overwritten") from None
    except OSError as exc:
        raise RecordError(f"cannot create record {path}: {exc.strerror}") from None


def _sync_folder(folder: Path) -> None:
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


def _schema_of(topic: str) -> dict[str, Any] | None:
    """The schema of a per-trial topic (None for the recommendation and unknown streams)."""
    if topic.startswith("/signal/"):
        return SIGNAL_SCHEMA
    if topic in SUMMARY_TOPICS:
        return TRIAL_SCHEMA
    return {"/command": COMMAND_SCHEMA, "/encoder": ENCODER_SCHEMA}.get(topic)


def _raw_records(stream: IO[bytes]) -> Iterator[Any]:
    """The MCAP records of a file up to its end, or up to the first damaged or cut-off record."""
    try:
        yield from StreamReader(stream, validate_crcs=True, record_size_limit=1 << 30).records
    except Exception:  # a crash leaves a cut-off chunk: what came before it is what counts
        return


def _rounded(values: np.ndarray, decimals: int) -> np.ndarray:
    # Rounding keeps the JSON short at far finer than sensor resolution; orjson writes numpy
    # arrays directly (an order of magnitude faster than json on lists), NaN as null.
    return np.ascontiguousarray(np.round(np.asarray(values, dtype=float), decimals))


def _command_message(trial: int, telemetry: Telemetry) -> dict[str, Any]:
    angles = np.asarray(telemetry.command_deg, dtype=float).reshape(len(telemetry.command_t), len(telemetry.joints))
    return {"trial": trial, "t_s": _rounded(telemetry.command_t, 5), "joints": list(telemetry.joints),
            "angles_deg": _rounded(angles.T, 3)}


def _encoder_message(trial: int, telemetry: Telemetry) -> dict[str, Any]:
    counts = np.asarray(telemetry.encoder_counts, dtype=np.int64).reshape(-1, 2)
    return {"trial": trial, "t_s": _rounded(telemetry.encoder_t, 5),
            "left": np.ascontiguousarray(counts[:, 0]), "right": np.ascontiguousarray(counts[:, 1])}


def _signal_message(trial: int, signal: Signal) -> dict[str, Any]:
    values = np.asarray(signal.values, dtype=float).reshape(len(signal.t), -1)
    return {"trial": trial, "t_s": _rounded(signal.t, 5), "columns": list(signal.columns),
            "unit": signal.unit, "values": _rounded(values.T, 6)}


def _finite(value: Any) -> Any:
    """JSON has no NaN or infinity: write them as null."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, (np.floating, np.integer)):
        return _finite(value.item())
    if isinstance(value, dict):
        return {str(k): _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, np.ndarray):
        return _finite(value.tolist())
    return value


# ----------------------------------------------------------------------------- reading


@dataclass
class Record:
    """Everything read back from a run's record."""

    trials: list[RecordedTrial]
    metadata: dict[str, dict[str, str]]
    recommendation: dict[str, Any] | None
    complete: bool
    problem: str = ""
    attempts: list[RecordedTrial] = field(default_factory=list)  # the retried attempts, in order
    retests: list[RecordedTrial] = field(default_factory=list)

    def attempts_of(self, index: int) -> list[RecordedTrial]:
        """The retried attempts of trial ``index`` (its last attempt is in ``trials``, if finished)."""
        return [a for a in self.attempts if a.record.index == index]


def read_record(path: str | os.PathLike[str]) -> Record:
    """Read a record, finished or not: every trial whose messages reached the disk.

    A file cut off by a crash yields the trials before the cut (``complete`` is False and
    ``problem`` says where it stopped). Nothing in a record is executed: it is JSON data.
    """
    path = Path(path)
    try:
        stream = open(path, "rb")
    except OSError as exc:
        raise RecordError(f"cannot read record {path}: {exc.strerror}; give the path of a run's trials.mcap") from None
    with stream:
        return _read_stream(path, stream)


def read_trials(path: str | os.PathLike[str]) -> list[RecordedTrial]:
    """The finished trials of a record (see :func:`read_record`)."""
    return read_record(path).trials


def _read_stream(path: Path, stream: IO[bytes]) -> Record:
    parts: dict[int, dict[str, Any]] = {}
    groups: dict[str, list[RecordedTrial]] = {topic: [] for topic in SUMMARY_TOPICS}
    reader = _Collector()
    problem = ""
    try:
        for kind, payload in reader.records(stream):
            if kind == "metadata":
                continue
            topic, message = payload
            _collect(topic, message, parts, groups, reader)
    except RecordError as exc:
        raise RecordError(f"{path}: {exc}") from None
    except Exception as exc:  # a damaged or foreign file can fail anywhere in the parse: keep what was read
        problem = f"{type(exc).__name__}: {exc}"
        if not reader.saw_header:
            raise RecordError(f"{path} is not a gaitlab MCAP record ({problem}); give the path of a run's trials.mcap") from None
    return Record(groups["/trial"], reader.metadata, reader.recommendation, reader.complete and not problem, problem,
                  groups["/attempt"], groups["/retest"])


class _Collector:
    """Walks the raw MCAP records, remembering metadata and whether the footer was reached."""

    def __init__(self) -> None:
        self.metadata: dict[str, dict[str, str]] = {}
        self.recommendation: dict[str, Any] | None = None
        self.saw_header = False
        self.complete = False
        self._topics: dict[int, str] = {}

    def records(self, stream: IO[bytes]) -> Iterator[tuple[str, Any]]:
        # The streaming reader needs no summary section, so it also reads unfinished files;
        # CRCs are checked so a damaged chunk ends the read instead of yielding garbage.
        for record in StreamReader(stream, validate_crcs=True, record_size_limit=1 << 30).records:
            if isinstance(record, Header):
                if record.profile != PROFILE:
                    raise RecordError(f"this MCAP file was written by {record.library or 'an unknown writer'} "
                                      f"(profile {record.profile!r}), not by gaitlab; give a run's trials.mcap")
                self.saw_header = True
            elif isinstance(record, Metadata):
                self.metadata[record.name] = dict(record.metadata)
                yield "metadata", record
            elif isinstance(record, Footer):
                self.complete = True
            elif isinstance(record, Channel):
                self._topics[record.id] = record.topic
            elif isinstance(record, Message):
                yield "message", (self._topics[record.channel_id], json.loads(record.data))


def _collect(topic: str, message: dict[str, Any], parts: dict[int, dict[str, Any]],
             groups: dict[str, list[RecordedTrial]], collector: _Collector) -> None:
    if topic == "/recommendation":
        collector.recommendation = message
        return
    if topic in SUMMARY_TOPICS:
        groups[topic].append(_recorded_trial(message, parts.pop(int(message["index"]), {})))
        return
    if topic not in ("/command", "/encoder") and not topic.startswith("/signal/"):
        return  # a stream this version does not know: skip it rather than guess
    trial = int(message["trial"])
    parts.setdefault(trial, {})[topic] = message


def _recorded_trial(message: dict[str, Any], parts: dict[str, Any]) -> RecordedTrial:
    known = {k: v for k, v in message.items() if k in TrialRecord.__dataclass_fields__}
    known = {k: (float("nan") if v is None and k != "told" else v) for k, v in known.items()}  # JSON null: NaN
    return RecordedTrial(TrialRecord(**known), _telemetry(parts))


def _telemetry(parts: dict[str, Any]) -> Telemetry:
    command = parts.get("/command", {"t_s": [], "joints": [], "angles_deg": []})
    encoder = parts.get("/encoder", {"t_s": [], "left": [], "right": []})
    angles = np.asarray(command["angles_deg"], dtype=float).T.reshape(len(command["t_s"]), len(command["joints"]))
    counts = np.stack([np.asarray(encoder["left"], dtype=np.int64),
                       np.asarray(encoder["right"], dtype=np.int64)], axis=1).reshape(-1, 2)
    signals = {topic.removeprefix("/signal/"): _signal(m) for topic, m in parts.items()
               if topic.startswith("/signal/")}
    return Telemetry(np.asarray(encoder["t_s"], dtype=float), counts, np.asarray(command["t_s"], dtype=float),
                     angles, tuple(command["joints"]), signals)


def _signal(message: dict[str, Any]) -> Signal:
    t = np.asarray(message["t_s"], dtype=float)
    values = np.asarray(message["values"], dtype=float).T.reshape(len(t), len(message["columns"]))
    return Signal(t, values, tuple(message["columns"]), message.get("unit", ""))
