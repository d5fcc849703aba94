"""The run streamed live to Foxglove (``foxglove.enabled=true``) through the official ``foxglove-sdk``.

The SDK's WebSocket server (the Foxglove WebSocket protocol; in Foxglove: Open connection,
Foxglove WebSocket, ``ws://HOST:PORT``) carries the record's own topics with the record's JSON
Schemas: every attempt's event on its kind's topic (``/trial``, ``/attempt``, ``/retest``,
``/play``), its ``/command``, ``/encoder`` and ``/signal/...`` messages, and the per-sample
``/encoder/sample``, ``/tf`` and ``/scene`` topics (always live: streaming them costs the run
little), then ``/recommendation``. The messages are made by :mod:`gaitlab.recording` as the
recorder makes them, so what Foxglove shows live is what the record holds. A stream that cannot
start is a warning; the run goes on.
"""

from __future__ import annotations

import json
import logging
import sys
import time
from typing import TYPE_CHECKING, Any, TextIO

import orjson

from gaitlab.events import TrialEvent
from gaitlab.recording.messages import (COMMAND_TOPIC, ENCODER_TOPIC, EVENT_TOPICS, RECOMMENDATION_TOPIC, schema_name,
                                        schemas, telemetry_messages)
from gaitlab.recording.samples import SAMPLE_TOPICS, sample_messages
from gaitlab.schema import encode

if TYPE_CHECKING:
    from gaitlab.contracts import Telemetry
    from gaitlab.runner import Run
    from gaitlab.settings import FoxgloveConfig
    from gaitlab.summary import RunSummary
    from gaitlab.trials import Measured

LOG = logging.getLogger("gaitlab")
#: the topics advertised from the start, so a client can subscribe before the first trial
KNOWN_TOPICS = (*EVENT_TOPICS.values(), COMMAND_TOPIC, ENCODER_TOPIC, *SAMPLE_TOPICS, RECOMMENDATION_TOPIC)
#: messages kept per viewer before the oldest is dropped: a few attempts' worth (one is ~1 200 messages
#: at 40 Hz), so a viewer that is slow for a moment loses nothing (the SDK's default is 1 024)
BACKLOG = 16_384
_stream: Stream | None = None


class Stream:
    """The SDK's WebSocket server and one channel per topic, in a context of gaitlab's own."""

    def __init__(self, settings: FoxgloveConfig):
        import foxglove

        self._foxglove = foxglove
        self.context = foxglove.Context()
        self.server = foxglove.start_server(name="gaitlab", host=settings.host, port=settings.port,
                                            context=self.context, message_backlog_size=BACKLOG)
        self.host = settings.host
        self.channels: dict[str, Any] = {}
        for topic in KNOWN_TOPICS:
            self.channel(topic)

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.server.port}"

    def channel(self, topic: str) -> Any:
        if topic not in self.channels:
            name = schema_name(topic)
            schema = self._foxglove.Schema(name=name, encoding="jsonschema", data=json.dumps(schemas()[name]).encode())
            self.channels[topic] = self._foxglove.Channel(topic, schema=schema, message_encoding="json",
                                                          context=self.context)
        return self.channels[topic]

    def log(self, topic: str, log_ns: int, message: Any) -> None:
        self.channel(topic).log(orjson.dumps(message, option=orjson.OPT_SERIALIZE_NUMPY), log_time=log_ns)

    def event(self, event: TrialEvent, telemetry: Telemetry) -> None:
        """One attempt, as the recorder writes it: telemetry, samples, then the event at its end."""
        start_ns = int(event.started_at * 1e9) or time.time_ns()
        for topic, message in telemetry_messages(event, telemetry):
            self.log(topic, start_ns, message)
        for topic, log_ns, message in sample_messages(event, telemetry, start_ns):
            self.log(topic, log_ns, message)
        self.log(EVENT_TOPICS[event.kind], start_ns + int(event.robot_s * 1e9), encode(event))

    def recommendation(self, message: dict[str, Any]) -> None:
        self.log(RECOMMENDATION_TOPIC, time.time_ns(), message)

    def stop(self) -> None:
        self.server.stop()


def stream_for(settings: FoxgloveConfig, out: TextIO | None = None) -> Stream | None:
    """The process's stream (started, its address printed, on first use); None when it cannot start."""
    global _stream
    if _stream is None:
        try:
            _stream = Stream(settings)
        except Exception as exc:  # no stream is never a reason for the run not to go on
            LOG.warning("gaitlab: the Foxglove stream is not served: %s; the run goes on", exc)
            return None
        from gaitlab import console

        console.say(f"gaitlab: Foxglove stream {_stream.url} (Foxglove: Open connection, Foxglove WebSocket)",
                    out or sys.stdout)
    return _stream


class StreamedJob:
    """The runner's watch hook and the run's end, sent to the stream."""

    def __init__(self, stream: Stream):
        self.stream = stream

    def watch(self, run: Run, measured: Measured | None) -> None:
        if measured is not None:
            self.stream.event(measured.event, measured.telemetry)

    def finished(self, summary: RunSummary | None) -> None:
        rec = summary.recommendation if summary is not None else None
        if summary is not None and rec is not None:
            self.stream.recommendation({"policy": rec.policy.tolist(), "physical": summary.physical,
                                        "estimate": rec.estimate, "basis": rec.basis, "trials": len(summary.trials)})
