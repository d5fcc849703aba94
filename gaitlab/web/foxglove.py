"""The run streamed live to Foxglove (``foxglove.enabled=true``) through the official ``foxglove-sdk``.

The SDK's WebSocket server (the Foxglove WebSocket protocol; in Foxglove: Open connection,
Foxglove WebSocket, ``ws://HOST:PORT``) carries the record's own topics with the record's JSON
Schemas: every attempt's event on its kind's topic (``/trial``, ``/attempt``, ``/retest``,
``/play``), its ``/command``, ``/encoder`` and ``/signal/...`` messages (each robot's signals
announced as the run starts), and the per-sample ``/encoder/sample``, ``/tf`` and ``/scene``
topics (always live: streaming them costs the run little), then ``/recommendation``. The
encoder samples go out as the robot hands them out during the trial; the rest once the attempt
is recorded, made by :mod:`gaitlab.recording` as the recorder makes them, so what Foxglove
shows is what the record holds (the scene also draws the legs). A stream that cannot start is a
warning; the run goes on.
"""

from __future__ import annotations

import atexit
import json
import logging
import sys
import time
from typing import TYPE_CHECKING, Any, TextIO

import orjson

from gaitlab.events import TrialEvent
from gaitlab.recording.messages import (COMMAND_TOPIC, ENCODER_TOPIC, EVENT_TOPICS, RECOMMENDATION_TOPIC,
                                        SIGNAL_PREFIX, schema_name, schemas, telemetry_messages)
from gaitlab.recording.samples import SAMPLE_TOPICS, encoder_sample_messages, sample_messages
from gaitlab.schema import encode

if TYPE_CHECKING:
    import numpy as np

    from gaitlab.contracts import Motion, Telemetry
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
#: how long the process waits at its end for the stream's last messages to go out
LINGER_S = 0.5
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

    def event(self, event: TrialEvent, telemetry: Telemetry, motion: Motion | None = None, sent: int = 0) -> None:
        """One attempt, as the recorder writes it: telemetry, samples (but the ``sent`` encoder
        samples that went out live), the legs' scene (``motion``), then the event at its end."""
        start_ns = _start_ns(event)
        for topic, message in telemetry_messages(event, telemetry):
            self.log(topic, start_ns, message)
        for topic, log_ns, message in sample_messages(event, telemetry, start_ns, motion, sent):
            self.log(topic, log_ns, message)
        self.log(EVENT_TOPICS[event.kind], start_ns + int(event.robot_s * 1e9), encode(event))

    def samples(self, event: TrialEvent, t: np.ndarray, counts: np.ndarray) -> None:
        """A running attempt's newest encoder samples on ``/encoder/sample``, at their own times."""
        for topic, log_ns, message in encoder_sample_messages(event, t, counts, _start_ns(event)):
            self.log(topic, log_ns, message)

    def recommendation(self, message: dict[str, Any]) -> None:
        self.log(RECOMMENDATION_TOPIC, time.time_ns(), message)

    def close_at_exit(self) -> None:
        """Before the process ends: a moment for the SDK's sender to pass on what it still holds
        (the run's ``/recommendation``, logged as the run ends), then each viewer's connection is
        closed. An exit alone, or a stop at once, cut it off and a viewer missed the run's end."""
        time.sleep(LINGER_S)
        self.server.stop()


def _start_ns(event: TrialEvent) -> int:
    return int(event.started_at * 1e9) or time.time_ns()


def stream_for(settings: FoxgloveConfig, out: TextIO | None = None) -> Stream | None:
    """The process's stream (started, its address printed, on first use); None when it cannot start."""
    global _stream
    if _stream is None:
        try:
            _stream = Stream(settings)
            atexit.register(_stream.close_at_exit)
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
        self.motion: Motion | None = None
        self.live_of: TrialEvent | None = None  # the attempt whose samples went out live, and how many
        self.live_sent = 0

    def watch(self, run: Run, measured: Measured | None) -> None:
        """The run starting (its robot's signal topics announced), then each recorded attempt."""
        if measured is None:
            self.motion = run.robot.motion()
            for name in run.robot.signals():
                self.stream.channel(SIGNAL_PREFIX + name)
            return
        sent = self.live_sent if measured.event is self.live_of else 0
        self.stream.event(measured.event, measured.telemetry, self.motion, sent)

    def samples(self, event: TrialEvent, t: np.ndarray, counts: np.ndarray) -> None:
        """The runner's live sample hook: the samples go out now, not again with the attempt."""
        if event is not self.live_of:
            self.live_of, self.live_sent = event, 0
        self.stream.samples(event, t, counts)
        self.live_sent += len(t)

    def told(self, run: Run) -> None:
        """Foxglove gets the run's recommendation once, at its end (``/recommendation``)."""

    def finished(self, summary: RunSummary | None) -> None:
        rec = summary.recommendation if summary is not None else None
        if summary is not None and rec is not None:
            self.stream.recommendation({"policy": rec.policy.tolist(), "physical": summary.physical,
                                        "estimate": rec.estimate, "basis": rec.basis, "trials": len(summary.trials)})
