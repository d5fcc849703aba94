"""What the live views ask of a run changes nothing in it: the record with the live page and the
Foxglove stream watching is the record without them, and asking an optimiser for its
recommendation after every tell leaves its asks as they were."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import orjson
import pytest
from mcap.reader import make_reader

from gaitlab.contracts import SearchSpace
from gaitlab.registry import Registry
from helpers import run_gaitlab

#: wall-clock facts of an attempt, which differ between any two runs
WALL_CLOCK = ("started_at", "duration_s", "waited_s", "timestamp")
RUN = ("budget=3", "optimiser=bayes", "foxglove.samples=on", "protocol.rest_s=0")


def payloads(record: Path) -> dict[str, list[bytes]]:
    """Every message of the record by topic, as stored (but the wall-clock fields: events' times,
    the Foxglove messages' timestamps)."""
    out: dict[str, list[bytes]] = {}
    with open(record, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(log_time_order=False):
            data = message.data
            if channel.topic in ("/trial", "/attempt", "/retest", "/play", "/echo", "/tf", "/scene"):
                data = orjson.dumps(_without_wall_clock(orjson.loads(data)))
            out.setdefault(channel.topic, []).append(data)
    return out


def _without_wall_clock(value: object) -> object:
    if isinstance(value, dict):
        return {k: _without_wall_clock(v) for k, v in value.items() if k not in WALL_CLOCK}
    if isinstance(value, list):
        return [_without_wall_clock(v) for v in value]
    return value


def test_a_runs_record_is_the_same_with_the_live_page_and_stream_watching_it(outside: Path):
    plain = run_gaitlab(*RUN, "hydra.run.dir=plain", cwd=outside)
    watched = run_gaitlab(*RUN, "web.enabled=true", "web.port=0", "foxglove.enabled=true", "foxglove.port=0",
                          "hydra.run.dir=watched", cwd=outside)
    assert plain.code == 0 and watched.code == 0, (plain.stderr, watched.stderr)
    assert "live page http://" in watched.stdout and "Foxglove stream ws://" in watched.stdout
    assert "Traceback" not in (outside / "watched" / "gaitlab.log").read_text()  # no view failed quietly
    recorded, seen = payloads(outside / "plain" / "trials.mcap"), payloads(outside / "watched" / "trials.mcap")
    assert {"/trial", "/encoder", "/command", "/encoder/sample", "/signal/pose"} <= set(recorded)
    assert set(seen) == set(recorded)
    for topic, messages in recorded.items():
        assert seen[topic] == messages, topic


@pytest.mark.parametrize("name", Registry.load().names("optimiser"))
def test_asking_an_optimiser_for_its_recommendation_after_every_tell_changes_none_of_its_asks(name: str):
    cls = Registry.load().get("optimiser", name).cls
    config = cls.conformance_config()
    if config is None:
        pytest.skip(f"optimiser {name!r} needs a map to build; tests/test_repertoire.py checks it on one")
    space = SearchSpace(tuple(f"p{i}" for i in range(4)), (None,) * 4)
    asks: dict[bool, list[np.ndarray]] = {}
    for recommending in (False, True):
        optimiser = cls(space, config, 7)
        asks[recommending] = []
        for _ in range(14):
            policy = optimiser.ask()
            asks[recommending].append(policy)
            optimiser.tell(policy, float(-np.sum((policy - 0.3) ** 2)))
            if recommending:
                optimiser.recommend()
    assert np.array_equal(np.array(asks[False]), np.array(asks[True]))


def test_a_resumed_runs_page_starts_with_every_recorded_attempt(outside: Path):
    """The page of a resumed run shows what its record holds: the trials and the attempts its
    outcome rules ran again (with their robot time), not the closed trials alone."""
    from gaitlab.operator import Operator
    from gaitlab.recording import read_record
    from gaitlab.resume import resume
    from gaitlab.web.live import LiveJob
    from gaitlab.web.server import Page

    rules = ("exploits.threshold=0.0001", "outcomes.suspect.penalty=-5", "outcomes.suspect.retries=1")
    first = run_gaitlab("budget=3", "seed=4", "optimiser=hillclimb", "gait=osc", "protocol.cycles=1",
                        "protocol.rest_s=0", *rules, "hydra.run.dir=run", cwd=outside)
    assert first.code == 0, first.stderr
    recorded = read_record(outside / "run" / "trials.mcap")
    assert len(recorded.attempts) > 0    # the rules ran some attempts again
    job = LiveJob(Page("127.0.0.1", 0), "", "run", Operator())
    shown: list[dict] = []

    def watch(run, measured):  # type: ignore[no-untyped-def]
        job.watch(run, measured)
        if measured is None:   # as the run starts, before any new attempt
            shown.append(job.state.snapshot())

    resume(outside / "run", Registry.load(), ["budget=4"], watch=watch)
    assert len(shown[0]["rows"]) == len(recorded.events)
    assert shown[0]["robot_minutes"] == pytest.approx(sum(e.event.robot_s for e in recorded.events) / 60.0)
