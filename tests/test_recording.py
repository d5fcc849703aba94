"""The MCAP record: the official reader, every message against its schema, unfinished, damaged and
foreign files, and records of the first format."""

from __future__ import annotations

import json
import math
from pathlib import Path

import jsonschema
import numpy as np
import orjson
import pytest
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader

from gaitlab.contracts import Signal, Telemetry
from gaitlab.errors import RecordError
from gaitlab.events import Action, Kind, Outcome, RetestOf, Stage, TrialEvent
from gaitlab.recording import RecommendationMessage, Recorder, read_record, read_trials, schemas

JOINTS = ("left.1", "left.2", "left.3", "right.1", "right.2", "right.3")
DATA = Path(__file__).parent / "data"


def telemetry(seed: int) -> Telemetry:
    rng = np.random.default_rng(seed)
    t = np.arange(60) * 0.025
    counts = np.cumsum(rng.integers(0, 5, size=(60, 2)), axis=0)
    angles = 90 + 30 * rng.standard_normal((60, 6))
    pose = Signal(t, np.stack([t * 0.1, np.zeros_like(t), np.sin(t)], axis=1), ("x_m", "y_m", "pitch_deg"), "m,m,deg")
    return Telemetry(t, counts, t, angles, JOINTS, {"pose": pose}, {"noise": {"friction": 0.9}})


def event(number: int, tel: Telemetry, kind: Kind = Kind.TRIAL) -> TrialEvent:
    c1, c2 = tel.final_counts
    return TrialEvent(kind=kind, number=number, policy=[0.25, 0.5], physical={"a": 45.0, "b": 90.0}, gait="interp4",
                      fitness=float(c1 + c2), terms={"c1": float(c1), "c2": float(c2)}, action=Action.TELL,
                      told=float(c1 + c2), started_at=1.7e9 + number, robot_s=1.5, final_counts=[c1, c2],
                      info=tel.info, robot_index=number - 1)


METADATA = {"config": {"yaml": "budget: 3\n"}, "plugins": {"gait": "interp4 (gaitlab 0.1.0)"},
            "gaitlab": {"format": "2", "samples": "true"}}


def write(path: Path, n: int, finish: bool = True, offsets: list[int] | None = None) -> list[Telemetry]:
    tels = [telemetry(i) for i in range(n)]
    recorder = Recorder(path, METADATA)
    for i, tel in enumerate(tels):
        recorder.write(event(i + 1, tel), tel)
        if offsets is not None:
            offsets.append(path.stat().st_size)  # each event is on disk once write returns
    if finish:
        recorder.write_recommendation(RecommendationMessage([0.25, 0.5], {"a": 45.0}, 1.0, "best observed", n))
        recorder.close()
    return tels


def chunk_offsets(path: Path) -> list[tuple[int, int]]:
    """(start, end) of every chunk record in the file."""
    data, pos, found = path.read_bytes(), 8, []
    while pos + 9 <= len(data):
        opcode, length = data[pos], int.from_bytes(data[pos + 1:pos + 9], "little")
        if opcode == 0x06:
            found.append((pos, pos + 9 + length))
        if opcode == 0x02:  # footer
            break
        pos += 9 + length
    return found


def test_official_reader_sees_one_message_per_trial_and_json_schemas(tmp_path):
    path = tmp_path / "trials.mcap"
    write(path, 3)
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        topics = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
        trials = [json.loads(m.data) for _, _, m in reader.iter_messages(topics=["/trial"])]
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert set(topics) == {"/trial", "/echo", "/command", "/encoder", "/signal/pose", "/recommendation",
                           "/encoder/sample", "/tf", "/scene"}
    assert all(s.encoding == "jsonschema" for s in topics.values())
    assert topics["/tf"].name == "foxglove.FrameTransform" and topics["/scene"].name == "foxglove.SceneUpdate"
    assert [(t["kind"], t["number"]) for t in trials] == [("trial", 1), ("trial", 2), ("trial", 3)]
    assert metadata["config"]["yaml"] == metadata["config.copy"]["yaml"] == "budget: 3\n"
    assert metadata["plugins"]["gait"] == "interp4 (gaitlab 0.1.0)"


def validate_every_message(path: Path) -> int:
    """Each message against its own channel's schema, with the official reader; how many."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        count = 0
        for schema, channel, message in reader.iter_messages():
            jsonschema.validate(json.loads(message.data), json.loads(schema.data))
            count += 1
    return count


def test_every_message_validates_against_its_own_schema(tmp_path):
    path = tmp_path / "trials.mcap"
    tels = [telemetry(i) for i in range(4)]
    with Recorder(path, METADATA) as recorder:
        recorder.write(event(1, tels[0]), tels[0])
        refused = TrialEvent(Kind.ATTEMPT, 2, [0.1, 0.9], outcome=Outcome.REFUSED, stage=Stage.LIMITS,
                             reason="left.2 would go to 181.00 deg", action=Action.RETRY)  # fitness NaN, told null
        recorder.write(refused, Telemetry(np.zeros(0), np.zeros((0, 2), dtype=int), np.zeros(0), np.zeros((0, 6)),
                                          JOINTS))
        retest = event(1, tels[2], Kind.RETEST)
        retest.retest, retest.action, retest.told = RetestOf("trial 1", 1, 1), Action.NONE, None
        recorder.write(retest, tels[2])
        recorder.write_recommendation(RecommendationMessage([0.25, 0.5], {"a": 45.0}, math.nan, "best observed", 1))
    samples = 2 * (60 + 60 + 1)  # two attempts with telemetry: encoder samples, pose transforms, a scene
    assert validate_every_message(path) == 4 + 3 + 2 + 4 + 1 + samples  # events, echoes, telemetry, recommendation
    assert set(schemas()) == {"gaitlab.TrialEvent", "gaitlab.Command", "gaitlab.Encoder", "gaitlab.Signal",
                              "gaitlab.Recommendation", "gaitlab.EncoderSample", "foxglove.FrameTransform",
                              "foxglove.SceneUpdate"}


def test_per_sample_topics_play_the_encoders_and_the_pose_at_their_own_times(tmp_path):
    path = tmp_path / "trials.mcap"
    tels = write(path, 2)
    with open(path, "rb") as f:
        reader = make_reader(f)
        samples = [(m.log_time, json.loads(m.data)) for _, _, m in reader.iter_messages(topics=["/encoder/sample"])]
        poses = [(m.log_time, json.loads(m.data)) for _, _, m in reader.iter_messages(topics=["/tf"])]
    assert len(samples) == len(poses) == 2 * 60
    first = [s for _, s in samples if s["of"]["number"] == 1]
    assert [s["left"] for s in first] == tels[0].encoder_counts[:, 0].tolist()
    assert [s["right"] for s in first] == tels[0].encoder_counts[:, 1].tolist()
    times = [t for t, _ in samples]
    assert times == sorted(times) and times[1] - times[0] == 25_000_000  # 0.025 s apart, in log time
    t_ns, tf = poses[10]
    assert (tf["parent_frame_id"], tf["child_frame_id"]) == ("world", "robot")
    assert tf["translation"]["x"] == pytest.approx(0.25 * 0.1) and tf["translation"]["z"] == 0.0
    assert tf["timestamp"]["sec"] * 10**9 + tf["timestamp"]["nsec"] == t_ns
    assert tf["rotation"]["y"] == pytest.approx(math.sin(-math.radians(math.sin(0.25)) / 2), abs=1e-6)
    assert read_record(path).trials[0].telemetry.encoder_counts.tolist() == tels[0].encoder_counts.tolist()
    plain = tmp_path / "plain.mcap"  # a run that does not ask for them (foxglove.samples=off) has none
    with Recorder(plain, {"gaitlab": {"format": "2", "samples": "false"}}) as recorder:
        recorder.write(event(1, tels[0]), tels[0])
    with open(plain, "rb") as f:
        channels = make_reader(f).get_summary().channels.values()
    assert not {c.topic for c in channels} & {"/encoder/sample", "/tf", "/scene"}


def test_a_long_trial_with_per_sample_topics_is_one_chunk_and_reads_back_whole(tmp_path):
    """A 15 s trial at 25 ms steps writes far more than the MCAP writer's default chunk of 1 MiB
    in per-sample topics; the chunk still ends only with the event, so its telemetry reads back."""
    rng = np.random.default_rng(3)
    t = np.arange(3000) * 0.005
    counts = np.cumsum(rng.integers(0, 5, size=(3000, 2)), axis=0)
    pose = Signal(t, np.stack([t * 0.1, np.zeros_like(t), np.sin(t)], axis=1), ("x_m", "y_m", "pitch_deg"), "m,m,deg")
    long = Telemetry(t, counts, t, 90 + 30 * rng.standard_normal((3000, 6)), JOINTS, {"pose": pose})
    path = tmp_path / "trials.mcap"
    with Recorder(path, METADATA) as recorder:
        recorder.write(event(1, long), long)
        recorder.write(event(2, long), long)
    assert len(chunk_offsets(path)) == 2  # one per event (the default would split each into several)
    for trial in read_record(path).trials:
        assert trial.telemetry.encoder_counts.tolist() == counts.tolist()
        assert trial.telemetry.command_deg.shape == (3000, 6)


def test_round_trip_restores_events_and_telemetry(tmp_path):
    path = tmp_path / "trials.mcap"
    tels = write(path, 2)
    rec = read_record(path)
    assert rec.complete and rec.problem == "" and rec.format == "2"
    assert rec.recommendation.basis == "best observed"
    back = rec.trials[1].telemetry
    np.testing.assert_array_equal(back.encoder_counts, tels[1].encoder_counts)
    np.testing.assert_allclose(back.command_deg, tels[1].command_deg, atol=1e-3)
    np.testing.assert_allclose(back.signals["pose"].values, tels[1].signals["pose"].values, atol=1e-6)
    assert back.joints == JOINTS
    assert rec.trials[1].event == event(2, tels[1])


def test_unfinished_file_gives_every_flushed_trial(tmp_path):
    path = tmp_path / "trials.mcap"
    write(path, 4, finish=False)  # no footer, as after SIGKILL
    rec = read_record(path)
    assert [t.event.number for t in rec.trials] == [1, 2, 3, 4]
    assert not rec.complete and rec.damage == [] and "cut off" in rec.cut


@pytest.mark.parametrize("whole, fraction", [(1, 0.5), (3, 0.1), (3, 0.9)])
def test_truncated_file_gives_the_trials_before_the_cut(tmp_path, whole, fraction):
    path = tmp_path / "trials.mcap"
    offsets: list[int] = []
    write(path, 5, offsets=offsets)
    data = path.read_bytes()
    start, end = next(c for c in chunk_offsets(path) if c[0] >= offsets[whole - 1])  # trial `whole` + 1's chunk
    cut = start + int((end - start) * fraction)  # inside it (its message indexes follow it)
    path.write_bytes(data[:cut])
    trials = read_trials(path)
    assert [t.event.number for t in trials] == list(range(1, whole + 1))
    assert all(len(t.telemetry.encoder_counts) == 60 for t in trials)


@pytest.mark.parametrize("damaged", [0, 2])
def test_a_damaged_chunk_costs_only_its_own_telemetry(tmp_path, damaged):
    """The event of the damaged chunk comes back from the next chunk's echo; every later trial reads,
    even when the damaged chunk is the first (which registered every channel)."""
    path = tmp_path / "trials.mcap"
    tels = write(path, 5)
    start, end = chunk_offsets(path)[damaged]
    data = bytearray(path.read_bytes())
    data[(start + end) // 2] ^= 0x10  # one flipped bit inside the compressed data
    path.write_bytes(bytes(data))
    rec = read_record(path)
    assert [t.event.number for t in rec.trials] == [1, 2, 3, 4, 5]
    assert [t.recovered for t in rec.trials] == [n == damaged for n in range(5)]
    assert len(rec.trials[damaged].telemetry.encoder_t) == 0
    for n in set(range(5)) - {damaged}:
        np.testing.assert_array_equal(rec.trials[n].telemetry.encoder_counts, tels[n].encoder_counts)
    assert not rec.complete and any(f"trial {damaged + 1} attempt 1 was lost" in d for d in rec.damage)


def test_a_flipped_bit_in_a_metadata_record_loses_no_trial(tmp_path):
    path = tmp_path / "trials.mcap"
    write(path, 4)
    data = bytearray(path.read_bytes())
    where = data.index(b"budget: 3")
    data[where + 8] ^= 0x01  # the config now says "budget: 2": its crc32 no longer matches
    path.write_bytes(bytes(data))
    rec = read_record(path)
    assert [t.event.number for t in rec.trials] == [1, 2, 3, 4]
    assert rec.config_yaml == "budget: 3\n"  # from the copy
    assert any("metadata 'config'" in d and "damaged" in d for d in rec.damage)


def test_a_flipped_length_field_is_skipped_and_the_rest_reads(tmp_path):
    path = tmp_path / "trials.mcap"
    write(path, 4)
    data = bytearray(path.read_bytes())
    where = data.index(b"plugins") - 4 - 9  # the plugins metadata record's opcode
    data[where + 5] ^= 0x40  # its length field: the official stream reader gives up here
    path.write_bytes(bytes(data))
    with pytest.raises(Exception):
        list(StreamReader(open(path, "rb"), validate_crcs=True).records)
    rec = read_record(path)
    assert [t.event.number for t in rec.trials] == [1, 2, 3, 4] and rec.damage


def test_a_string_policy_is_a_one_line_error(tmp_path):
    path = tmp_path / "trials.mcap"
    tel = telemetry(0)
    bad = event(1, tel)
    with Recorder(path, METADATA) as recorder:
        recorder._message("/trial", 1, {**orjson.loads(orjson.dumps(_plain(bad))), "policy": "abc"})
    with pytest.raises(RecordError, match=r"the /trial message\.policy is 'abc', not a list"):
        read_record(path)


def test_a_record_of_the_first_format_replays_reports_and_resumes_in_the_current_one(outside):
    """Its config names the settings of the detector the model replaced: left out, as documented."""
    from helpers import run_gaitlab

    (outside / "old").mkdir()
    (outside / "old" / "trials.mcap").write_bytes((DATA / "record-format1.mcap").read_bytes())
    replayed = run_gaitlab("robot=replay", "robot.log=old/trials.mcap", "hydra.run.dir=again", cwd=outside)
    assert replayed.code == 0, replayed.stderr
    assert "replay: answers 6 logged, 0 repeat, 0 nearest" in replayed.stdout
    reported = run_gaitlab("report", "old", "--no-gif", cwd=outside)
    assert reported.code == 0, reported.stderr
    resumed = run_gaitlab("resume", "old", "budget=6", cwd=outside)
    assert resumed.code == 0, resumed.stderr
    record = read_record(outside / "old" / "trials.mcap")
    assert record.format == "2" and record.metadata["gaitlab"]["format"] == "2" and len(record.trials) == 6
    assert [t.event.number for t in record.trials] == [1, 2, 3, 4, 5, 6]


def _plain(e: TrialEvent) -> dict:
    from gaitlab.schema import encode

    return encode(e)


def test_a_record_of_the_first_format_reads_as_events():
    """A record written by gaitlab before the trial event: trials from 0, re-tests from 1,000,000."""
    rec = read_record(DATA / "record-format1.mcap")
    assert rec.format == "1" and rec.complete
    assert [(e.event.kind, e.event.number) for e in rec.events] == \
        [(Kind.TRIAL, 1), (Kind.TRIAL, 2), (Kind.TRIAL, 3), (Kind.TRIAL, 4), (Kind.RETEST, 1), (Kind.RETEST, 2)]
    assert [e.event.robot_index for e in rec.events] == [0, 1, 2, 3, 1_000_000, 1_000_001]
    assert all(e.event.told == e.event.fitness for e in rec.trials)
    assert rec.retests[0].event.retest == RetestOf("recommendation", 4, 1)
    assert rec.recommendation.best_observed.number == 4
    assert len(rec.trials[0].telemetry.command_t) == 20


def test_foreign_file_is_a_clear_error(tmp_path):
    path = tmp_path / "notes.mcap"
    path.write_text("this is not an mcap file\n")
    with pytest.raises(RecordError, match="not a gaitlab MCAP record"):
        read_record(path)


def test_mcap_from_another_writer_is_refused(tmp_path):
    from mcap.writer import Writer

    path = tmp_path / "other.mcap"
    with open(path, "wb") as f:
        writer = Writer(f)
        writer.start(profile="ros2", library="someone-else")
        writer.finish()
    with pytest.raises(RecordError, match="not by gaitlab"):
        read_record(path)


def test_existing_record_is_never_overwritten(tmp_path):
    path = tmp_path / "trials.mcap"
    write(path, 1)
    before = path.read_bytes()
    with pytest.raises(RecordError, match="already exists"):
        Recorder(path, {})
    assert path.read_bytes() == before


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(RecordError, match="cannot read record"):
        read_record(tmp_path / "nope.mcap")
