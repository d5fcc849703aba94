"""Per-sample messages of an attempt, for Foxglove's panels (written beside the per-trial topics).

The per-trial ``/encoder`` and ``/signal/pose`` messages hold a whole attempt as arrays, which
tools read at once but Foxglove's Plot and 3D panels cannot play as time goes by. So each
attempt also gets, at each sample's own log time:

- ``/encoder/sample`` (``gaitlab.EncoderSample``): ``of``, ``t_s``, ``left``, ``right``: the Plot
  panel draws ``/encoder/sample.left`` as a continuous series across trials;
- ``/tf`` (Foxglove's well-known ``foxglove.FrameTransform``): the robot's pose (``/signal/pose``:
  x forward, y up, pitch) as frame ``robot`` in frame ``world`` (x forward, z up; pitch nose-up is a
  rotation about -y), so the 3D panel moves the robot;
- ``/scene`` (``foxglove.SceneUpdate``), once per attempt: a box standing for the chassis,
  locked to frame ``robot``.

The reader skips these topics (the per-trial messages hold the same numbers), so records with
or without them read the same. The JSON Schemas of the two Foxglove types are their published
fields, in JSON encoding.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gaitlab.contracts import Telemetry
from gaitlab.events import TrialEvent

SAMPLE_TOPIC, TF_TOPIC, SCENE_TOPIC = "/encoder/sample", "/tf", "/scene"
SAMPLE_TOPICS = {SAMPLE_TOPIC: "gaitlab.EncoderSample", TF_TOPIC: "foxglove.FrameTransform",
                 SCENE_TOPIC: "foxglove.SceneUpdate"}
#: the chassis box the 3D panel draws (m): length, width, height
CHASSIS_M = (0.20, 0.15, 0.06)

_NUMBER = {"type": "number"}
_TIME = {"type": "object", "title": "time", "properties": {"sec": {"type": "integer", "minimum": 0},
                                                           "nsec": {"type": "integer", "minimum": 0}}}
_VECTOR = {"type": "object", "properties": {"x": _NUMBER, "y": _NUMBER, "z": _NUMBER}}
_QUATERNION = {"type": "object", "properties": {"x": _NUMBER, "y": _NUMBER, "z": _NUMBER, "w": _NUMBER}}
_POSE = {"type": "object", "properties": {"position": _VECTOR, "orientation": _QUATERNION}}
_COLOR = {"type": "object", "properties": {"r": _NUMBER, "g": _NUMBER, "b": _NUMBER, "a": _NUMBER}}
_CUBE = {"type": "object", "properties": {"pose": _POSE, "size": _VECTOR, "color": _COLOR}}
_ARRAY = {"type": "array"}
_ENTITY = {"type": "object", "properties": {
    "timestamp": _TIME, "frame_id": {"type": "string"}, "id": {"type": "string"}, "lifetime": _TIME,
    "frame_locked": {"type": "boolean"}, "metadata": _ARRAY, "arrows": _ARRAY,
    "cubes": {"type": "array", "items": _CUBE}, "spheres": _ARRAY, "cylinders": _ARRAY, "lines": _ARRAY,
    "triangles": _ARRAY, "texts": _ARRAY, "models": _ARRAY}}


def sample_schemas() -> dict[str, dict[str, Any]]:
    """The JSON Schemas of the per-sample topics, by schema name."""
    of = {"type": "object", "properties": {"kind": {"type": "string"}, "number": {"type": "integer"},
                                           "attempt": {"type": "integer"}}}
    return {
        "gaitlab.EncoderSample": {
            "title": "gaitlab.EncoderSample", "description": "One sample of the wheel encoders during an attempt",
            "type": "object", "required": ["of", "t_s", "left", "right"],
            "properties": {"of": of, "t_s": {"type": "number", "description": "from the attempt's start, s"},
                           "left": {"type": "integer"}, "right": {"type": "integer"}}},
        "foxglove.FrameTransform": {
            "title": "foxglove.FrameTransform", "description": "A transform between two reference frames",
            "type": "object", "properties": {"timestamp": _TIME, "parent_frame_id": {"type": "string"},
                                             "child_frame_id": {"type": "string"}, "translation": _VECTOR,
                                             "rotation": _QUATERNION}},
        "foxglove.SceneUpdate": {
            "title": "foxglove.SceneUpdate", "description": "An update to the entities of a 3D scene",
            "type": "object", "properties": {"deletions": _ARRAY, "entities": {"type": "array", "items": _ENTITY}}},
    }


def _stamp(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def sample_messages(event: TrialEvent, telemetry: Telemetry, start_ns: int) -> list[tuple[str, int, dict[str, Any]]]:
    """The (topic, log time ns, message) triples of one attempt's samples, in time order per topic."""
    of = {"kind": event.kind.value, "number": event.number, "attempt": event.attempt}
    out: list[tuple[str, int, dict[str, Any]]] = []
    t = np.asarray(telemetry.encoder_t, dtype=float)
    counts = np.asarray(telemetry.encoder_counts, dtype=np.int64).reshape(-1, 2).tolist()
    for t_s, (left, right) in zip(np.round(t, 5).tolist(), counts):
        out.append((SAMPLE_TOPIC, start_ns + int(t_s * 1e9), {"of": of, "t_s": t_s, "left": left, "right": right}))
    pose = telemetry.signals.get("pose")
    if pose is not None and len(pose.t) and {"x_m", "y_m"} <= set(pose.columns):
        out.append((SCENE_TOPIC, start_ns, _scene(start_ns)))
        out += _transforms(pose, start_ns)
    return out


def _transforms(pose: Any, start_ns: int) -> list[tuple[str, int, dict[str, Any]]]:
    values = np.asarray(pose.values, dtype=float).reshape(len(pose.t), -1)
    column = {name: k for k, name in enumerate(pose.columns)}
    x, z = values[:, column["x_m"]], values[:, column["y_m"]]
    pitch = np.radians(values[:, column["pitch_deg"]]) if "pitch_deg" in column else np.zeros(len(x))
    half = -pitch / 2.0  # nose up (pitch > 0) turns +x towards +z: a rotation about -y
    rows = np.round(np.column_stack([x, z, np.sin(half), np.cos(half)]), 6).tolist()
    out = []
    for t_s, (px, pz, qy, qw) in zip(np.asarray(pose.t, dtype=float).tolist(), rows):
        ns = start_ns + int(t_s * 1e9)
        out.append((TF_TOPIC, ns, {"timestamp": _stamp(ns), "parent_frame_id": "world", "child_frame_id": "robot",
                                   "translation": {"x": px, "y": 0.0, "z": pz},
                                   "rotation": {"x": 0.0, "y": qy, "z": 0.0, "w": qw}}))
    return out


def _scene(ns: int) -> dict[str, Any]:
    length, width, height = CHASSIS_M
    cube = {"pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
            "size": {"x": length, "y": width, "z": height}, "color": {"r": 0.2, "g": 0.45, "b": 0.8, "a": 0.9}}
    entity = {"timestamp": _stamp(ns), "frame_id": "robot", "id": "chassis", "lifetime": {"sec": 0, "nsec": 0},
              "frame_locked": True, "metadata": [], "arrows": [], "cubes": [cube], "spheres": [], "cylinders": [],
              "lines": [], "triangles": [], "texts": [], "models": []}
    return {"deletions": [], "entities": [entity]}
