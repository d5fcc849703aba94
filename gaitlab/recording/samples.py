"""Per-sample messages of an attempt, for Foxglove's panels (written beside the per-trial topics).

The per-trial ``/encoder`` and ``/signal/pose`` messages hold a whole attempt as arrays, which
tools read at once but Foxglove's Plot and 3D panels cannot play as time goes by. So each
attempt also gets, at each sample's own log time:

- ``/encoder/sample`` (``gaitlab.EncoderSample``): ``of``, ``t_s``, ``left``, ``right``: the Plot
  panel draws ``/encoder/sample.left`` as a continuous series across trials;
- ``/tf`` (Foxglove's well-known ``foxglove.FrameTransform``): the robot's pose (``/signal/pose``:
  x forward, y up, pitch) as frame ``robot`` in frame ``world`` (x forward, z up; pitch nose-up is a
  rotation about -y), so the 3D panel moves the robot;
- ``/scene`` (``foxglove.SceneUpdate``): once per attempt a box standing for the chassis, locked
  to frame ``robot``; and, for a robot that declares its legs' links (:meth:`Robot.motion`), the
  legs at each command: each leg's coxa, femur and tibia as a line from its hip at the box's front
  corner, placed by the joint angles the robot measured (``/signal/joint_deg``) or else those
  commanded, through the same kinematics as the exploit detector's :func:`gaitlab.exploits.foot`.

The reader skips these topics (the per-trial messages hold the same numbers), so records with
or without them read the same. The JSON Schemas of the two Foxglove types are their published
fields, in JSON encoding.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gaitlab.contracts import Motion, Telemetry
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
_LINE = {"type": "object", "properties": {
    "type": {"type": "integer", "description": "0 line strip, 1 line loop, 2 line list"}, "pose": _POSE,
    "thickness": _NUMBER, "scale_invariant": {"type": "boolean"}, "points": {"type": "array", "items": _VECTOR},
    "color": _COLOR, "colors": {"type": "array", "items": _COLOR}, "indices": {"type": "array", "items": {"type": "integer"}}}}
_ARRAY = {"type": "array"}
_ENTITY = {"type": "object", "properties": {
    "timestamp": _TIME, "frame_id": {"type": "string"}, "id": {"type": "string"}, "lifetime": _TIME,
    "frame_locked": {"type": "boolean"}, "metadata": _ARRAY, "arrows": _ARRAY,
    "cubes": {"type": "array", "items": _CUBE}, "spheres": _ARRAY, "cylinders": _ARRAY, "lines": {"type": "array", "items": _LINE},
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


def sample_messages(event: TrialEvent, telemetry: Telemetry, start_ns: int, motion: Motion | None = None,
                    skip_samples: int = 0) -> list[tuple[str, int, dict[str, Any]]]:
    """The (topic, log time ns, message) triples of one attempt's samples, in time order per topic
    (``motion``: the robot's legs, drawn in the scene; ``skip_samples``: encoder samples already sent)."""
    out = encoder_sample_messages(event, telemetry.encoder_t, telemetry.encoder_counts, start_ns)[skip_samples:]
    pose = telemetry.signals.get("pose")
    if pose is not None and len(pose.t) and {"x_m", "y_m"} <= set(pose.columns):
        out.append((SCENE_TOPIC, start_ns, _scene(start_ns)))
        out += _transforms(pose, start_ns)
    if motion is not None:
        out += _leg_scenes(telemetry, motion, start_ns)
    return out


def encoder_sample_messages(event: TrialEvent, t: Any, counts: Any, start_ns: int) -> list[tuple[str, int, dict[str, Any]]]:
    """``/encoder/sample`` messages of some of an attempt's samples (as the robot hands them out, or all)."""
    of = {"kind": event.kind.value, "number": event.number, "attempt": event.attempt}
    rows = np.asarray(counts, dtype=np.int64).reshape(-1, 2).tolist()
    return [(SAMPLE_TOPIC, start_ns + int(t_s * 1e9), {"of": of, "t_s": t_s, "left": left, "right": right})
            for t_s, (left, right) in zip(np.round(np.asarray(t, dtype=float), 5).tolist(), rows)]


# ----------------------------------------------------------------------------- the legs


def leg_points(angles: np.ndarray, motion: Motion, side: str) -> np.ndarray:
    """(..., 4, 3): one leg's hip, coxa end, knee and foot (m, from the hip; x forward, y left, z up)
    for (..., 3) servo angles. The coxa swings the leg about the vertical axis (90: square to the
    body, outwards), the femur and tibia move in the vertical plane through it: the foot is where
    :func:`gaitlab.exploits.foot` puts it."""
    s = np.radians(np.clip(np.asarray(angles, dtype=float), 0.0, 180.0) - 90.0)
    q, a, b = s[..., 0], s[..., 1], s[..., 2]
    outward = 1.0 if side != "right" else -1.0
    along = np.stack([np.sin(q), outward * np.cos(q), np.zeros_like(q)], axis=-1)
    up = np.array([0.0, 0.0, 1.0])
    coxa = motion.coxa_m * along
    knee = coxa + motion.femur_m * (np.cos(a)[..., None] * along + np.sin(a)[..., None] * up)
    foot = knee + motion.tibia_m * (np.sin(a + b)[..., None] * along - np.cos(a + b)[..., None] * up)
    return np.stack([np.zeros_like(coxa), coxa, knee, foot], axis=-2)


def legs_of(angles: np.ndarray, joints: tuple[str, ...], motion: Motion) -> list[tuple[str, np.ndarray]]:
    """Each leg the angles hold, as (side, its points over time (n, 4, 3)), mirrored servos read as 180 - s."""
    out = []
    for leg, mirror in zip(motion.legs, motion.mirrors):
        if all(j in joints for j in leg):
            servo = np.asarray(angles, dtype=float)[:, [joints.index(j) for j in leg]]
            out.append((leg[0].split(".")[0], leg_points(180.0 - servo if mirror else servo, motion, leg[0].split(".")[0])))
    return out


def side_view(angles: np.ndarray, joints: tuple[str, ...], motion: Motion) -> list[dict[str, Any]]:
    """Each leg seen from the side over time: its side and the fore-aft and height (m) of its four points."""
    return [{"side": side, "x_m": np.round(points[..., 0], 4).tolist(), "z_m": np.round(points[..., 2], 4).tolist()}
            for side, points in legs_of(angles, joints, motion)]


def _leg_angles(telemetry: Telemetry) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
    """When and at which angles the legs were: as measured (``joint_deg``), else as commanded."""
    measured = telemetry.signals.get("joint_deg")
    if measured is not None and len(measured.t):
        return np.asarray(measured.t, dtype=float), np.asarray(measured.values, dtype=float), tuple(measured.columns)
    return (np.asarray(telemetry.command_t, dtype=float), np.asarray(telemetry.command_deg, dtype=float),
            tuple(telemetry.joints))


def _leg_scenes(telemetry: Telemetry, motion: Motion, start_ns: int) -> list[tuple[str, int, dict[str, Any]]]:
    t, angles, joints = _leg_angles(telemetry)
    legs = legs_of(angles.reshape(len(t), -1), joints, motion) if len(t) else []
    if not legs:
        return []
    out = []
    for k, t_s in enumerate(t.tolist()):
        ns = start_ns + int(t_s * 1e9)
        lines = [_line(_hip(side) + points[k]) for side, points in legs]
        out.append((SCENE_TOPIC, ns, {"deletions": [], "entities": [_entity(ns, "legs", lines=lines)]}))
    return out


def _hip(side: str) -> np.ndarray:
    """Where a leg's hip sits in frame ``robot``: the chassis box's front corner on its side."""
    length, width, _ = CHASSIS_M
    return np.array([length / 2, (width / 2) * (-1.0 if side == "right" else 1.0), 0.0])


def _line(points: np.ndarray) -> dict[str, Any]:
    return {"type": 0, "pose": _IDENTITY, "thickness": 0.012, "scale_invariant": False,
            "points": [{"x": x, "y": y, "z": z} for x, y, z in np.round(points, 5).tolist()],
            "color": {"r": 0.95, "g": 0.5, "b": 0.1, "a": 1.0}, "colors": [], "indices": []}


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


_IDENTITY = {"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}


def _scene(ns: int) -> dict[str, Any]:
    length, width, height = CHASSIS_M
    cube = {"pose": _IDENTITY, "size": {"x": length, "y": width, "z": height},
            "color": {"r": 0.2, "g": 0.45, "b": 0.8, "a": 0.9}}
    return {"deletions": [], "entities": [_entity(ns, "chassis", cubes=[cube])]}


def _entity(ns: int, name: str, **primitives: list[dict[str, Any]]) -> dict[str, Any]:
    """A scene entity in frame ``robot`` (moving with it), holding ``primitives`` (cubes=[...], lines=[...])."""
    entity: dict[str, Any] = {"timestamp": _stamp(ns), "frame_id": "robot", "id": name, "lifetime": {"sec": 0, "nsec": 0},
                              "frame_locked": True, "metadata": []}
    for kind in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models"):
        entity[kind] = primitives.get(kind, [])
    return entity
