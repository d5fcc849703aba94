"""The one package that owns MCAP: writing a run's record and reading it back.

A record is one MCAP file of JSON messages with JSON Schemas (readable by the official ``mcap``
reader and viewable in Foxglove), one channel per stream:

- ``/trial``: one message per closed trial (the attempt that closed it): a
  :class:`~gaitlab.events.TrialEvent`;
- ``/attempt``: every earlier attempt of a trial, the ones its outcome rule ran again;
- ``/retest``: each re-run of an incumbent policy, never told; ``/play``: each repetition of
  ``gaitlab play``;
- ``/command``, ``/encoder``, ``/signal/<name>``: the attempt's telemetry, written just before
  its event in the same chunk (``of`` names the event);
- ``/echo``: the previous chunk's event again, so a damaged chunk costs only its telemetry;
- ``/recommendation``: the run's pick, written when the run ends.

Metadata records hold the resolved config (twice), the plugins' names and versions, the gait's
parameters and the robot's facts. :mod:`.writer` writes, :mod:`.reader` reads (finished, cut-off
or damaged files), :mod:`.messages` holds the message types whose schemas are generated.
"""

from gaitlab.recording.messages import (BestObserved, RecommendationMessage, RetestSummary, schema_name,
                                        schemas)
from gaitlab.recording.reader import Record, RecordedEvent, read_record, read_trials
from gaitlab.recording.writer import FORMAT, Recorder, sync_folder

__all__ = ["FORMAT", "BestObserved", "Record", "RecordedEvent", "RecommendationMessage", "Recorder",
           "RetestSummary", "read_record", "read_trials", "schema_name", "schemas", "sync_folder"]
