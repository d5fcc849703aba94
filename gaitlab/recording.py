"""The one module that owns MCAP: writing a run's trials and reading them back.

A run's record is one MCAP file of JSON messages with JSON-Schema schemas (readable by the
official ``mcap`` reader and viewable in Foxglove), one channel per stream:

- ``/trial``: exactly one message per finished trial (policy, fitness and terms, outcome, timings);
- ``/command``: the joint angles commanded at each step of the trial (one message per trial,
  arrays over the steps, so recording costs a small, fixed share of a trial);
- ``/encoder``: the left and right encoder counts sampled during the trial;
- ``/signal/<name>``: anything else the robot measured (IMU, simulator ground truth);
- ``/recommendation``: the optimiser's pick, written when the run ends.

The resolved config and the plugins' names and versions are MCAP metadata records.

Each trial's messages form one chunk that is flushed before the next trial starts, so a run
killed with SIGKILL keeps every finished trial, and :func:`read_trials` reads a file that was
never finished. The file is fsynced at most once a second, so a power cut loses at most that.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
from mcap.records import Channel, Footer, Header, Message, Metadata
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from gaitlab.contracts import Signal, Telemetry
from gaitlab.errors import RecordError

PROFILE = "gaitlab"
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
        try:
            self._stream: IO[bytes] = open(self.path, "xb")
        except FileExistsError:
            raise RecordError(f"record {self.path} already exists; choose a new run folder "
                              f"(hydra.run.dir=...) so no recorded trial is overwritten") from None
        except OSError as exc:
            raise RecordError(f"cannot create record {self.path}: {exc.strerror}") from None
        self._writer = Writer(self._stream, compression=CompressionType.ZSTD)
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

    def write_trial(self, record: TrialRecord, telemetry: Telemetry) -> None:
        """Write one trial (telemetry, then its ``/trial`` message) and flush it to disk."""
        start_ns = self._trial_start_ns(record.started_at)
        k = record.index
        self._write("/command", COMMAND_SCHEMA, start_ns, _command_message(k, telemetry))
        self._write("/encoder", ENCODER_SCHEMA, start_ns, _encoder_message(k, telemetry))
        for name, signal in telemetry.signals.items():
            self._write(f"/signal/{name}", SIGNAL_SCHEMA, start_ns, _signal_message(k, signal))
        end_ns = start_ns + int(record.simulated_s * 1e9)
        self._write("/trial", TRIAL_SCHEMA, end_ns, _finite(asdict(record)))
        self._clock_ns = max(self._clock_ns, end_ns)
        self._writer.flush()
        self._maybe_sync()
        self.trials_written += 1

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

    def __enter__(self) -> TrialRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ internals

    def _trial_start_ns(self, started_at: float) -> int:
        # Log times follow the wall clock on a real robot; a simulator runs faster than its
        # own clock, so trials are laid end to end on the record's timeline instead.
        return max(int(started_at * 1e9), self._clock_ns + 1)

    def _write(self, topic: str, schema: dict[str, Any], log_ns: int, message: dict[str, Any]) -> None:
        channel = self._channels.get(topic) or self._register(topic, schema)
        data = json.dumps(message, separators=(",", ":"), allow_nan=False).encode()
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


def _rounded(values: np.ndarray, decimals: int) -> list[Any]:
    # Rounding keeps the JSON short (and fast to write) at far finer than sensor resolution.
    return np.round(np.asarray(values, dtype=float), decimals).tolist()


def _command_message(trial: int, telemetry: Telemetry) -> dict[str, Any]:
    angles = np.asarray(telemetry.command_deg, dtype=float).reshape(len(telemetry.command_t), -1)
    return {"trial": trial, "t_s": _rounded(telemetry.command_t, 5), "joints": list(telemetry.joints),
            "angles_deg": _rounded(angles.T, 3)}


def _encoder_message(trial: int, telemetry: Telemetry) -> dict[str, Any]:
    counts = np.asarray(telemetry.encoder_counts, dtype=np.int64).reshape(-1, 2)
    return {"trial": trial, "t_s": _rounded(telemetry.encoder_t, 5),
            "left": counts[:, 0].tolist(), "right": counts[:, 1].tolist()}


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
    trials: list[RecordedTrial] = []
    reader = _Collector()
    problem = ""
    try:
        for kind, payload in reader.records(stream):
            if kind == "metadata":
                continue
            topic, message = payload
            _collect(topic, message, parts, trials, reader)
    except RecordError as exc:
        raise RecordError(f"{path}: {exc}") from None
    except Exception as exc:  # a damaged or foreign file can fail anywhere in the parse: keep what was read
        problem = f"{type(exc).__name__}: {exc}"
        if not reader.saw_header:
            raise RecordError(f"{path} is not a gaitlab MCAP record ({problem}); give the path of a run's trials.mcap") from None
    return Record(trials, reader.metadata, reader.recommendation, reader.complete and not problem, problem)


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
             trials: list[RecordedTrial], collector: _Collector) -> None:
    if topic == "/recommendation":
        collector.recommendation = message
        return
    if topic == "/trial":
        trials.append(_recorded_trial(message, parts.pop(int(message["index"]), {})))
        return
    if topic not in ("/command", "/encoder") and not topic.startswith("/signal/"):
        return  # a stream this version does not know: skip it rather than guess
    trial = int(message["trial"])
    parts.setdefault(trial, {})[topic] = message


def _recorded_trial(message: dict[str, Any], parts: dict[str, Any]) -> RecordedTrial:
    known = {k: v for k, v in message.items() if k in TrialRecord.__dataclass_fields__}
    known = {k: (float("nan") if v is None else v) for k, v in known.items()}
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
