"""The mission channels' schemas: pydantic's, flattened into the subset Foxglove's JSON-schema
loader reads (services.messages.flat_json_schema). The loader itself runs on them in
tests/foxglove (node); here: the subset, and that real payloads match what it declares."""

from __future__ import annotations

import json

import pydantic_core
import pytest

from services.messages import TOPIC_MODELS, encode, flat_json_schema
from services.simulate import run_mission
from tests.support.missions import short_paper

LOADER_TYPES = {"boolean", "string", "number", "integer", "object", "array"}


def walk(node: dict, where: str):
    """Every schema node below `node`, with its path."""
    yield where, node
    for name, sub in node.get("properties", {}).items():
        yield from walk(sub, f"{where}.{name}")
    if isinstance(node.get("items"), dict):
        yield from walk(node["items"], f"{where}[]")


@pytest.mark.parametrize("topic", list(TOPIC_MODELS))
def test_flat_schema_is_in_the_loaders_subset(topic):
    model = TOPIC_MODELS[topic]
    flat = flat_json_schema(model)
    text = json.dumps(flat)
    for word in ("$ref", "$defs", "anyOf", "allOf", "prefixItems", '"null"'):
        assert word not in text, word
    assert flat["type"] == "object" and flat["title"] == model.__name__
    for where, node in walk(flat, model.__name__):
        if "oneOf" in node:  # only numeric constants (an enum Foxglove shows by name)
            assert all(isinstance(a["const"], int | float) for a in node["oneOf"]), where
            continue
        assert node.get("type") in LOADER_TYPES, where
        if node["type"] == "object":
            assert isinstance(node.get("properties"), dict), where
        if node["type"] == "array":
            assert node["items"].get("type") in LOADER_TYPES - {"array"}, where


def test_every_top_level_field_is_typed_or_said_untyped():
    for model in TOPIC_MODELS.values():
        flat = flat_json_schema(model)
        for name in model.model_fields:
            assert name in flat["properties"] or name in flat.get("description", ""), \
                f"{model.__name__}.{name}"


def matches(value, node: dict, where: str) -> None:
    """`value` has the type `node` declares (null where it says it may be)."""
    if value is None:
        assert "may be null" in node.get("description", ""), f"{where} is null"
        return
    if "oneOf" in node:
        assert value in [a["const"] for a in node["oneOf"]], where
        return
    kind = node["type"]
    python = {"boolean": bool, "string": str, "number": int | float, "integer": int,
              "object": dict, "array": list}[kind]
    assert isinstance(value, python) and (kind == "boolean" or not isinstance(value, bool)), \
        f"{where}: {value!r} is no {kind}"
    if kind == "object":
        for name in node.get("required", []):
            assert name in value, f"{where}.{name} missing"
        for name, sub in node["properties"].items():
            if name in value:
                matches(value[name], sub, f"{where}.{name}")
    elif kind == "array":
        assert node.get("minItems", 0) <= len(value) <= node.get("maxItems", len(value)), where
        for i, item in enumerate(value):
            matches(item, node["items"], f"{where}[{i}]")


def test_real_payloads_match_their_flat_schema(paper_spec):
    """Every message of a mission (spec to summary, the verdict with its nulls) has the types
    its channel's schema declares: what Foxglove is told is what it gets."""
    seen: list[tuple[str, bytes]] = []
    run_mission(short_paper(paper_spec), observers=[lambda t, m: seen.append((t, encode(m)))])
    topics = {t for t, _ in seen}
    assert {"spec", "plan", "state", "clearance", "events", "summary", "verdict"} <= topics
    schemas = {t: flat_json_schema(m) for t, m in TOPIC_MODELS.items()}
    for i, (topic, payload) in enumerate(seen):
        if topic in ("state", "clearance") and i % 25:
            continue  # a sample of the streams is enough
        matches(pydantic_core.from_json(payload), schemas[topic], topic)
