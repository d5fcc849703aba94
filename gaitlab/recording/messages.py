"""The record's message types and their JSON Schemas (generated from the dataclasses).

Every channel of a record has one of these schemas; every message written validates against
its channel's schema (``tests/test_recording.py`` checks each with ``jsonschema``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from gaitlab.contracts import Signal, Telemetry
from gaitlab.events import Kind, TrialEvent
from gaitlab.recording.samples import SAMPLE_TOPICS, sample_schemas
from gaitlab.schema import doc, json_schema

#: the topic of each event kind
EVENT_TOPICS = {Kind.TRIAL: "/trial", Kind.ATTEMPT: "/attempt", Kind.RETEST: "/retest", Kind.PLAY: "/play"}
#: the event that closed the previous chunk, repeated at the start of the next one
ECHO_TOPIC = "/echo"
COMMAND_TOPIC, ENCODER_TOPIC, SIGNAL_PREFIX = "/command", "/encoder", "/signal/"
RECOMMENDATION_TOPIC = "/recommendation"


@dataclass
class TelemetryOf:
    """Which event a telemetry message belongs to (the event written after it in the same chunk)."""

    kind: str = doc("trial, attempt, retest or play")
    number: int = doc("the event's number")
    attempt: int = doc("the event's attempt")


@dataclass
class CommandMessage:
    """Joint angles commanded during one attempt, one entry per step."""

    of: TelemetryOf = doc("the event these commands belong to")
    t_s: list[float] = doc("time of each step from the attempt's start, s")
    joints: list[str] = doc("the joint of each row of angles_deg")
    angles_deg: list[list[float]] = doc("angles_deg[j][i]: joint j at step i, degrees")


@dataclass
class EncoderMessage:
    """Wheel encoder counts since the attempt started (400 pulses per revolution on the platform)."""

    of: TelemetryOf = doc("the event these counts belong to")
    t_s: list[float] = doc("sample times from the attempt's start, s")
    left: list[int] = doc("left wheel count at each sample")
    right: list[int] = doc("right wheel count at each sample")


@dataclass
class SignalMessage:
    """A measured time series of one attempt: values[k][i] is column k at t_s[i]."""

    of: TelemetryOf = doc("the event this signal belongs to")
    name: str = doc("the signal's name (the topic is /signal/NAME)")
    t_s: list[float] = doc("sample times from the attempt's start, s")
    columns: list[str] = doc("the name of each row of values")
    unit: str = doc("the unit of each column")
    values: list[list[float]] = doc("values[k][i]: column k at sample i")


@dataclass
class BestObserved:
    """The best measured trial that the optimiser was told as measured (not a penalty)."""

    number: int = doc("its trial number")
    fitness: float = doc("its fitness")
    policy: list[float] = doc("its policy")


@dataclass
class RetestSummary:
    """One re-tested policy at the end of a run."""

    policy: list[float] = doc("the policy")
    source: str = doc("'recommendation' or 'trial N'")
    values: list[float] = doc("the fitness of each ok repeat")
    mean: float = doc("their mean")
    std: float = doc("their standard deviation")
    other_outcomes: int = doc("repeats that were not ok (not counted)")


@dataclass
class RecommendationMessage:
    """The run's pick at the end: the optimiser's recommendation, or the best re-tested policy."""

    policy: list[float] = doc("the recommended policy in the unit cube")
    physical: dict[str, float] = doc("parameter name -> value in its unit")
    estimate: float = doc("the fitness expected of it")
    basis: str = doc("how it was chosen, e.g. 'best posterior mean' or 're-tested: mean of 3 repeats'")
    trials: int = doc("trials in the run")
    best_observed: BestObserved | None = doc("the luckiest measured trial told as measured", default=None)
    optimiser_pick: dict[str, Any] | None = doc("the optimiser's own pick, when a re-test chose another",
                                                default=None)
    retest: list[RetestSummary] = doc("the final re-test", default_factory=list)
    stopped: str = doc("why the run ended early ('' when it ran its budget)", default="")


def schemas() -> dict[str, dict[str, Any]]:
    """Every message type's JSON Schema, by schema name."""
    return {
        "gaitlab.TrialEvent": json_schema(TrialEvent, "gaitlab.TrialEvent"),
        "gaitlab.Command": json_schema(CommandMessage, "gaitlab.Command"),
        "gaitlab.Encoder": json_schema(EncoderMessage, "gaitlab.Encoder"),
        "gaitlab.Signal": json_schema(SignalMessage, "gaitlab.Signal"),
        "gaitlab.Recommendation": json_schema(RecommendationMessage, "gaitlab.Recommendation"),
        **sample_schemas(),
    }


def schema_name(topic: str) -> str:
    """The schema of a topic's messages."""
    if topic in EVENT_TOPICS.values() or topic == ECHO_TOPIC:
        return "gaitlab.TrialEvent"
    if topic.startswith(SIGNAL_PREFIX):
        return "gaitlab.Signal"
    if topic in SAMPLE_TOPICS:
        return SAMPLE_TOPICS[topic]
    return {COMMAND_TOPIC: "gaitlab.Command", ENCODER_TOPIC: "gaitlab.Encoder",
            RECOMMENDATION_TOPIC: "gaitlab.Recommendation"}[topic]


# ----------------------------------------------------------------------------- telemetry -> messages
# Arrays go to orjson as numpy arrays (an order of magnitude faster than lists); rounding keeps
# the JSON short at far finer than any sensor's resolution, and rounding again gives the same
# numbers, so a record copied by a resume holds the same values.


#: decimals kept: times (10 us), commanded angles (0.001 deg), signal values
TIME_DECIMALS, ANGLE_DECIMALS, VALUE_DECIMALS = 5, 3, 6


def _rounded(values: Any, decimals: int) -> np.ndarray:
    return np.ascontiguousarray(np.round(np.asarray(values, dtype=float), decimals))


def as_recorded(telemetry: Telemetry) -> Telemetry:
    """The telemetry as its record will hold it (times, angles and signals at the record's
    precision): what a run scores and checks, so that a replay of the record, which reads these
    numbers back, scores and checks the same numbers."""
    signals = {name: replace(signal, t=_rounded(signal.t, TIME_DECIMALS),
                             values=_rounded(signal.values, VALUE_DECIMALS))
               for name, signal in telemetry.signals.items()}
    return replace(telemetry, encoder_t=_rounded(telemetry.encoder_t, TIME_DECIMALS),
                   command_t=_rounded(telemetry.command_t, TIME_DECIMALS),
                   command_deg=_rounded(telemetry.command_deg, ANGLE_DECIMALS), signals=signals)


def telemetry_messages(event: TrialEvent, telemetry: Telemetry) -> list[tuple[str, dict[str, Any]]]:
    """The (topic, message) pairs of one attempt's telemetry, in the order they are written."""
    of = {"kind": event.kind.value, "number": event.number, "attempt": event.attempt}
    joints = len(telemetry.joints)
    angles = np.asarray(telemetry.command_deg, dtype=float).reshape(len(telemetry.command_t), joints)
    counts = np.asarray(telemetry.encoder_counts, dtype=np.int64).reshape(-1, 2)
    messages = [
        (COMMAND_TOPIC, {"of": of, "t_s": _rounded(telemetry.command_t, TIME_DECIMALS),
                         "joints": list(telemetry.joints), "angles_deg": _rounded(angles.T, ANGLE_DECIMALS)}),
        (ENCODER_TOPIC, {"of": of, "t_s": _rounded(telemetry.encoder_t, TIME_DECIMALS),
                         "left": np.ascontiguousarray(counts[:, 0]), "right": np.ascontiguousarray(counts[:, 1])}),
    ]
    for name, signal in telemetry.signals.items():
        values = np.asarray(signal.values, dtype=float).reshape(len(signal.t), -1)
        messages.append((SIGNAL_PREFIX + name, {"of": of, "name": name, "t_s": _rounded(signal.t, TIME_DECIMALS),
                                                "columns": list(signal.columns), "unit": signal.unit,
                                                "values": _rounded(values.T, VALUE_DECIMALS)}))
    return messages


# ----------------------------------------------------------------------------- messages -> telemetry


@dataclass
class TelemetryParts:
    """The telemetry messages of one event as read (before they are checked and assembled)."""

    command: dict[str, Any] | None = None
    encoder: dict[str, Any] | None = None
    signals: dict[str, dict[str, Any]] = field(default_factory=dict)

    def add(self, topic: str, message: dict[str, Any]) -> None:
        if topic == COMMAND_TOPIC:
            self.command = message
        elif topic == ENCODER_TOPIC:
            self.encoder = message
        elif topic.startswith(SIGNAL_PREFIX):
            self.signals[topic.removeprefix(SIGNAL_PREFIX)] = message


def assemble(parts: TelemetryParts, event: TrialEvent) -> Telemetry:
    """The telemetry of an event from its messages (empty arrays where none were recorded).

    Raises ValueError when a message's arrays do not fit together (a record that was edited)."""
    command = parts.command or {"t_s": [], "joints": [], "angles_deg": []}
    encoder = parts.encoder or {"t_s": [], "left": [], "right": []}
    command_t = np.asarray(command["t_s"], dtype=float)
    joints = tuple(str(j) for j in command["joints"])
    angles = np.asarray(command["angles_deg"], dtype=float).T.reshape(len(command_t), len(joints))
    counts = np.stack([np.asarray(encoder["left"], dtype=np.int64),
                       np.asarray(encoder["right"], dtype=np.int64)], axis=1).reshape(-1, 2)
    signals = {name: _signal(message) for name, message in parts.signals.items()}
    return Telemetry(np.asarray(encoder["t_s"], dtype=float), counts, command_t, angles, joints, signals,
                     dict(event.info), faults=list(event.faults))


def _signal(message: dict[str, Any]) -> Signal:
    t = np.asarray(message["t_s"], dtype=float)
    values = np.asarray(message["values"], dtype=float).T.reshape(len(t), len(message["columns"]))
    return Signal(t, values, tuple(message["columns"]), str(message.get("unit", "")))


def finite_or_none(value: float) -> float | None:
    return value if math.isfinite(value) else None
