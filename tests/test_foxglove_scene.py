"""The Foxglove scene of a trial, checked against the foxglove-sdk's own message types: every
``/scene`` and ``/tf`` message is built field by field into the SDK's ``foxglove.messages``
classes (whose keyword-only constructors take exactly the schema's fields, with its types) and
encoded with the schema the SDK ships. The Foxglove app itself cannot run here."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from gaitlab.contracts import Protocol
from gaitlab.events import Kind, TrialEvent
from gaitlab.recording.samples import SCENE_TOPIC, TF_TOPIC, leg_points, sample_messages
from gaitlab.registry import Registry

messages = pytest.importorskip("foxglove.messages")
LINE_TYPES = {0: messages.LinePrimitiveLineType.LineStrip, 1: messages.LinePrimitiveLineType.LineLoop,
              2: messages.LinePrimitiveLineType.LineList}
#: the SDK class of each nested field of the scene's and the transforms' messages
FIELDS = {"timestamp": messages.Timestamp, "lifetime": messages.Duration, "pose": messages.Pose,
          "position": messages.Vector3, "orientation": messages.Quaternion, "size": messages.Vector3,
          "color": messages.Color, "colors": messages.Color, "points": messages.Point3,
          "entities": messages.SceneEntity, "cubes": messages.CubePrimitive, "lines": messages.LinePrimitive,
          "translation": messages.Vector3, "rotation": messages.Quaternion, "metadata": messages.KeyValuePair,
          "deletions": messages.SceneEntityDeletion}


def built(cls: type, message: dict[str, Any]) -> Any:
    """``message`` as an instance of the SDK's ``cls``: a field it does not have, or of another type, raises."""
    values = {}
    for name, value in message.items():
        if name == "type" and cls is messages.LinePrimitive:
            values[name] = LINE_TYPES[value]
        elif isinstance(value, list) and name in FIELDS:
            values[name] = [built(FIELDS[name], item) for item in value]
        elif isinstance(value, dict):
            values[name] = built(FIELDS[name], value)
        else:
            values[name] = value
    return cls(**values)


@pytest.fixture(scope="module")
def trial() -> tuple[Any, Any]:
    robot_cls = Registry.load().get("robot", "pymunk").cls
    robot = robot_cls(robot_cls.default_config(), 0)
    gait = Registry.load().get("gait", "interp4").cls()
    protocol = Protocol(steps=40, cycles=1)
    with robot:
        robot.rest(0.0)
        telemetry = robot.run_trial(gait.render(np.full(gait.dimension, 0.6), protocol.steps), protocol, 0)
    return telemetry, robot.motion()


def test_the_scene_draws_each_leg_from_its_joint_angles_in_the_sdks_own_message_types(trial: tuple[Any, Any]):
    telemetry, motion = trial
    event = TrialEvent(kind=Kind.TRIAL, number=1, policy=[])
    out = sample_messages(event, telemetry, 1_700_000_000_000_000_000, motion)
    scenes = [m for topic, _, m in out if topic == SCENE_TOPIC]
    legs = [s for s in scenes if s["entities"][0]["id"] == "legs"]
    assert len(legs) == len(telemetry.signals["joint_deg"].t)  # the legs at every measured sample
    for message in scenes:
        assert built(messages.SceneUpdate, message).encode()
    for message in [m for topic, _, m in out if topic == TF_TOPIC]:
        assert built(messages.FrameTransform, message).encode()
    lines = legs[0]["entities"][0]["lines"]
    assert len(lines) == 2 and all(len(line["points"]) == 4 for line in lines)  # hip, coxa end, knee, foot
    left, right = (np.array([[p["x"], p["y"], p["z"]] for p in line["points"]]) for line in lines)
    assert left[0, 1] > 0 > right[0, 1]  # the hips at the chassis' left and right front corners
    links = np.linalg.norm(np.diff(left, axis=0), axis=1)
    assert np.allclose(links, [motion.coxa_m, motion.femur_m, motion.tibia_m], atol=1e-4)  # the declared links


def test_a_legs_points_put_its_foot_where_the_exploit_detectors_kinematics_do(trial: tuple[Any, Any]):
    from gaitlab.exploits import foot

    _, motion = trial
    angles = np.random.default_rng(1).uniform(0.0, 180.0, (50, 3))
    points = leg_points(angles, motion, "left")
    fore_aft, height = foot(angles, motion)
    assert np.allclose(points[:, 3, 0], fore_aft) and np.allclose(points[:, 3, 2], height)


def test_a_runs_record_draws_the_legs_in_its_scene(tmp_path):
    """The record (foxglove.samples=on), not only the live stream, shows the legs moving."""
    import json

    from mcap.reader import make_reader

    from gaitlab import runner
    from test_outcomes import FAST, compose_run

    cfg = compose_run(*FAST, "optimiser=random", "budget=1", "foxglove.samples=on")
    runner.Run(runner.plan(cfg, Registry.load()), tmp_path / "run").execute()
    with open(tmp_path / "run" / "trials.mcap", "rb") as f:
        scenes = [json.loads(m.data) for _, _, m in make_reader(f).iter_messages(topics=[SCENE_TOPIC])]
    legs = [s for s in scenes if s["entities"][0]["id"] == "legs"]
    assert legs and all(len(s["entities"][0]["lines"]) == 2 for s in legs)
    assert built(messages.SceneUpdate, legs[0]).encode()


@pytest.mark.parametrize("before, after", [("off", "on"), ("on", "off")])
def test_a_resume_writes_samples_as_its_own_setting_says(tmp_path, before, after):
    """foxglove.samples of the resumed run decides (for the trials it copies too: samples are made
    from each trial's telemetry), and the metadata says so."""
    import json

    from mcap.reader import make_reader

    from gaitlab import runner
    from gaitlab.resume import resume
    from test_outcomes import FAST, compose_run

    cfg = compose_run(*FAST, "optimiser=random", "budget=1", f"foxglove.samples={before}")
    runner.Run(runner.plan(cfg, Registry.load()), tmp_path).execute()
    resume(tmp_path, Registry.load(), ["budget=2", f"foxglove.samples={after}"])
    with open(tmp_path / "trials.mcap", "rb") as f:
        reader = make_reader(f)
        numbers = {json.loads(m.data)["of"]["number"] for _, _, m in reader.iter_messages(topics=["/encoder/sample"])}
        facts = {r.name: r.metadata for r in reader.iter_metadata()}["gaitlab"]
    assert numbers == ({1, 2} if after == "on" else set())
    assert json.loads(facts["samples"]) is (after == "on") and facts["budget"] == "2"
