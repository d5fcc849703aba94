"""The MCAP record: round trip through the official reader, unfinished and damaged files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from gaitlab.contracts import Signal, Telemetry
from gaitlab.errors import RecordError
from gaitlab.recording import TrialRecord, TrialRecorder, read_record, read_trials

JOINTS = ("left.1", "left.2", "left.3", "right.1", "right.2", "right.3")


def telemetry(seed: int) -> Telemetry:
    rng = np.random.default_rng(seed)
    t = np.arange(60) * 0.025
    counts = np.cumsum(rng.integers(0, 5, size=(60, 2)), axis=0)
    angles = 90 + 30 * rng.standard_normal((60, 6))
    pose = Signal(t, np.stack([t * 0.1, np.zeros_like(t), np.sin(t)], axis=1), ("x_m", "y_m", "pitch_deg"), "m,m,deg")
    return Telemetry(t, counts, t, angles, JOINTS, {"pose": pose}, {"noise": {"friction": 0.9}})


def record(index: int, tel: Telemetry) -> TrialRecord:
    c1, c2 = tel.final_counts
    return TrialRecord(index=index, policy=[0.25, 0.5], physical={"a": 45.0, "b": 90.0}, gait="interp4",
                       fitness=float(c1 + c2), terms={"c1": float(c1), "c2": float(c2)}, started_at=1.7e9 + index,
                       simulated_s=1.5, final_counts=[c1, c2], info=tel.info)


def write(path: Path, n: int, finish: bool = True, sizes: list[int] | None = None) -> list[Telemetry]:
    tels = [telemetry(i) for i in range(n)]
    recorder = TrialRecorder(path, {"config": {"yaml": "budget: 3\n"}, "plugins": {"gait": "interp4 (gaitlab 0.1.0)"}})
    for i, tel in enumerate(tels):
        recorder.write_trial(record(i, tel), tel)
        if sizes is not None:
            sizes.append(path.stat().st_size)  # each trial is on disk once write_trial returns
    if finish:
        recorder.write_recommendation({"policy": [0.25, 0.5], "estimate": 1.0, "basis": "best observed"})
        recorder.close()
    return tels


def test_official_reader_sees_one_trial_message_per_trial_and_json_schemas(tmp_path):
    path = tmp_path / "trials.mcap"
    write(path, 3)
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        topics = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
        trials = [json.loads(m.data) for _, _, m in reader.iter_messages(topics=["/trial"])]
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert set(topics) == {"/trial", "/command", "/encoder", "/signal/pose", "/recommendation"}
    assert all(s.encoding == "jsonschema" for s in topics.values())
    assert [t["index"] for t in trials] == [0, 1, 2]
    assert metadata["config"]["yaml"] == "budget: 3\n"
    assert metadata["plugins"]["gait"] == "interp4 (gaitlab 0.1.0)"


def test_round_trip_restores_the_telemetry(tmp_path):
    path = tmp_path / "trials.mcap"
    tels = write(path, 2)
    rec = read_record(path)
    assert rec.complete and rec.problem == ""
    assert rec.recommendation["basis"] == "best observed"
    back = rec.trials[1].telemetry
    np.testing.assert_array_equal(back.encoder_counts, tels[1].encoder_counts)
    np.testing.assert_allclose(back.command_deg, tels[1].command_deg, atol=1e-3)
    np.testing.assert_allclose(back.signals["pose"].values, tels[1].signals["pose"].values, atol=1e-6)
    assert back.joints == JOINTS
    assert rec.trials[1].record.info == {"noise": {"friction": 0.9}}
    assert rec.trials[1].record.fitness == float(sum(tels[1].final_counts))


def test_unfinished_file_gives_every_flushed_trial(tmp_path):
    path = tmp_path / "trials.mcap"
    write(path, 4, finish=False)  # no footer, as after SIGKILL
    rec = read_record(path)
    assert [t.record.index for t in rec.trials] == [0, 1, 2, 3]
    assert not rec.complete


@pytest.mark.parametrize("whole, fraction", [(1, 0.5), (3, 0.1), (3, 0.9)])
def test_truncated_file_gives_the_trials_before_the_cut(tmp_path, whole, fraction):
    path = tmp_path / "trials.mcap"
    sizes: list[int] = []
    write(path, 5, sizes=sizes)
    data = path.read_bytes()
    cut = sizes[whole - 1] + int((sizes[whole] - sizes[whole - 1]) * fraction)  # inside trial `whole`
    path.write_bytes(data[:cut])
    trials = read_trials(path)
    assert [t.record.index for t in trials] == list(range(whole))
    assert all(len(t.telemetry.encoder_counts) == 60 for t in trials)


def test_damaged_chunk_stops_the_read_with_a_problem_not_garbage(tmp_path):
    path = tmp_path / "trials.mcap"
    write(path, 3)
    data = bytearray(path.read_bytes())
    middle = len(data) // 2
    data[middle:middle + 16] = b"\xff" * 16
    path.write_bytes(bytes(data))
    rec = read_record(path)
    assert rec.problem
    assert len(rec.trials) < 3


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
        TrialRecorder(path, {})
    assert path.read_bytes() == before


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(RecordError, match="cannot read record"):
        read_record(tmp_path / "nope.mcap")
