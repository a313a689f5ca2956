"""The schemas of a recording's channels: Flyalong's own messages and the Foxglove ones.

Flyalong channels carry `services.messages.json_schema(Model)` under the model's class name.
The Foxglove schemas are written here from the published definitions of the foxglove schemas
(github.com/foxglove/foxglove-sdk, schemas/jsonschema): same titles, field names, types and
required fields, for the parts Flyalong fills; Foxglove recognises a message by its schema
*name* (`foxglove.FrameTransforms`, ...) and decodes the JSON itself.
"""

from __future__ import annotations

import json
from functools import cache

from pydantic import BaseModel

from services.messages import TOPIC_MODELS, json_schema

# One model per mission topic (the key space: services.messages.Keys).
MODELS: dict[str, type[BaseModel]] = TOPIC_MODELS
MODELS_BY_NAME: dict[str, type[BaseModel]] = {m.__name__: m for m in MODELS.values()}


@cache
def model_schema(model: type[BaseModel]) -> bytes:
    return json.dumps(json_schema(model)).encode()


# --- Foxglove -------------------------------------------------------------------------------

def _numbers(title: str, names: str, doc: str = "") -> dict:
    return {"title": title, "type": "object",
            "properties": {n: {"type": "number", "description": f"{n} {doc}".strip()} for n in names},
            "required": list(names)}


TIME = {"type": "object", "title": "time", "properties": {
    "sec": {"type": "integer", "minimum": 0},
    "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}}
DURATION = {"type": "object", "title": "duration", "properties": {
    "sec": {"type": "integer"},
    "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}}
VECTOR3 = _numbers("foxglove.Vector3", "xyz", "component")
POINT3 = _numbers("foxglove.Point3", "xyz", "coordinate")
QUATERNION = _numbers("foxglove.Quaternion", "xyzw", "value")
COLOR = _numbers("foxglove.Color", "rgba", "(0-1)")
POSE = {"title": "foxglove.Pose", "type": "object",
        "properties": {"position": VECTOR3, "orientation": QUATERNION},
        "required": ["position", "orientation"]}

FRAME_TRANSFORM = {
    "title": "foxglove.FrameTransform",
    "description": "A transform between two reference frames in 3D space",
    "type": "object",
    "properties": {
        "timestamp": {**TIME, "description": "Timestamp of transform"},
        "parent_frame_id": {"type": "string", "description": "Name of the parent frame"},
        "child_frame_id": {"type": "string", "description": "Name of the child frame"},
        "translation": VECTOR3,
        "rotation": QUATERNION,
    },
    "required": ["timestamp", "parent_frame_id", "child_frame_id", "translation", "rotation"],
}
FRAME_TRANSFORMS = {
    "title": "foxglove.FrameTransforms",
    "description": "An array of FrameTransform messages",
    "type": "object",
    "properties": {"transforms": {"type": "array", "items": FRAME_TRANSFORM}},
    "required": ["transforms"],
}

LINE_PRIMITIVE = {
    "title": "foxglove.LinePrimitive",
    "type": "object",
    "properties": {
        "type": {"title": "foxglove.LineType", "oneOf": [
            {"title": "LINE_STRIP", "const": 0}, {"title": "LINE_LOOP", "const": 1},
            {"title": "LINE_LIST", "const": 2}]},
        "pose": POSE,
        "thickness": {"type": "number"},
        "scale_invariant": {"type": "boolean"},
        "points": {"type": "array", "items": POINT3},
        "color": COLOR,
        "colors": {"type": "array", "items": COLOR},
        "indices": {"type": "array", "items": {"type": "integer", "minimum": 0}},
    },
    "required": ["type", "pose", "thickness", "scale_invariant", "points", "color", "colors",
                 "indices"],
}
# The primitives Flyalong never fills are declared as arrays of objects: always empty here.
_UNUSED = ("arrows", "cubes", "spheres", "cylinders", "triangles", "texts", "models")
SCENE_ENTITY = {
    "title": "foxglove.SceneEntity",
    "type": "object",
    "properties": {
        "timestamp": TIME,
        "frame_id": {"type": "string"},
        "id": {"type": "string"},
        "lifetime": DURATION,
        "frame_locked": {"type": "boolean"},
        "metadata": {"type": "array", "items": {
            "title": "foxglove.KeyValuePair", "type": "object",
            "properties": {"key": {"type": "string"}, "value": {"type": "string"}},
            "required": ["key", "value"]}},
        "lines": {"type": "array", "items": LINE_PRIMITIVE},
        **{name: {"type": "array", "items": {"type": "object"}} for name in _UNUSED},
    },
    "required": ["timestamp", "frame_id", "id", "lifetime", "frame_locked", "metadata", "arrows",
                 "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models"],
}
SCENE_UPDATE = {
    "title": "foxglove.SceneUpdate",
    "description": "An update to the entities displayed in a 3D scene",
    "type": "object",
    "properties": {
        "deletions": {"type": "array", "items": {
            "title": "foxglove.SceneEntityDeletion", "type": "object",
            "properties": {"timestamp": TIME,
                           "type": {"title": "foxglove.SceneEntityDeletionType", "oneOf": [
                               {"title": "MATCHING_ID", "const": 0}, {"title": "ALL", "const": 1}]},
                           "id": {"type": "string"}},
            "required": ["timestamp", "type", "id"]}},
        "entities": {"type": "array", "items": SCENE_ENTITY},
    },
    "required": ["deletions", "entities"],
}
# The 3D panel loads a URDF from a `/robot_description` topic of this schema (its `data`).
STRING = {"title": "std_msgs/String", "type": "object",
          "properties": {"data": {"type": "string"}}, "required": ["data"]}

# topic -> (schema name, schema): the Foxglove channels of every recording, in this order.
FOXGLOVE_CHANNELS: dict[str, tuple[str, dict]] = {
    "/tf": ("foxglove.FrameTransforms", FRAME_TRANSFORMS),
    "/robot_description": ("std_msgs/String", STRING),
    "/target_description": ("std_msgs/String", STRING),
    "/scene/planned_path": ("foxglove.SceneUpdate", SCENE_UPDATE),
    "/scene/probe_trace": ("foxglove.SceneUpdate", SCENE_UPDATE),
}
