"""Flattened JSON schemas: the messages' schemas in the subset of JSON Schema that Foxglove's
(and Lichtblick's) loader reads, so a recording's mission channels can be plotted there.

That loader (`parseJsonSchema` of Foxglove's mcap-support) walks `properties` only and knows
six types: boolean, string (optionally base64), number/integer, object (with `properties`),
and arrays of one of those; a `oneOf` only of numeric constants. It throws on `$ref`, `anyOf`,
a type list, `prefixItems`, arrays of arrays and objects without `properties`. So, from
pydantic's schema of the same model:

- `$ref`s are inlined (the messages have no recursive types);
- an optional field (`anyOf [X, null]`) becomes X, leaves `required` and says "may be null" in
  its description (the loader reads a null as a missing value);
- a union of object types (the plan's segments) becomes one object with every alternative's
  fields, none required (a field with clashing types is left out);
- a fixed-length tuple becomes an array of its one item type with min/maxItems;
- a map (`dict[str, X]`) becomes an object with no declared properties;
- what cannot be written in that subset (an array of arrays) is left out of `properties`
  (the payload keeps it, the schema just does not type it) and named in the description.

The payloads are not changed: they travel, and are recorded, as pydantic writes them.
"""

from __future__ import annotations

import copy
from typing import Any

from pydantic import BaseModel

_SCALARS = {"boolean", "string", "number", "integer"}
_KEEP = ("title", "description", "enum", "const", "minimum", "maximum", "exclusiveMinimum",
         "exclusiveMaximum", "minLength", "maxLength", "pattern", "minItems", "maxItems",
         "contentEncoding", "default")


def flat_json_schema(model: type[BaseModel]) -> dict:
    """The model's JSON schema, flattened for Foxglove's loader (see the module's doc)."""
    doc = model.model_json_schema()
    flat = _Flattener(doc.get("$defs", {})).node(doc)
    if flat is None or flat.get("type") != "object":
        raise ValueError(f"{model.__name__} has no object schema")
    flat["title"] = model.__name__
    return flat


class _Flattener:
    def __init__(self, defs: dict[str, Any]) -> None:
        self.defs = defs

    def resolve(self, node: dict) -> dict:
        """Inline a `$ref` (the keys beside it, e.g. a description, win)."""
        while "$ref" in node:
            name = node["$ref"].rsplit("/", 1)[-1]
            node = {**copy.deepcopy(self.defs[name]), **{k: v for k, v in node.items() if k != "$ref"}}
        return node

    def node(self, node: dict) -> dict | None:
        """The flattened schema of one value, None if the subset cannot type it."""
        node = self.resolve(node)
        if "allOf" in node and len(node["allOf"]) == 1:
            inner = {**node["allOf"][0], **{k: v for k, v in node.items() if k != "allOf"}}
            return self.node(inner)
        alternatives = node.get("anyOf") or node.get("oneOf")
        if alternatives is not None and not _numeric_consts(alternatives):
            return self.union(node, alternatives)
        if alternatives is not None:
            return {"oneOf": [{"title": str(a.get("title", a["const"])), "const": a["const"]}
                              for a in alternatives], **_kept(node, ("title", "description"))}
        kind = node.get("type")
        if isinstance(kind, list):
            kinds = [k for k in kind if k != "null"]
            if len(kinds) != 1:
                return None
            nullable = len(kinds) < len(kind)
            node = {**node, "type": kinds[0]}
            kind = kinds[0]
            if nullable:
                node = _may_be_null(node)
        if kind is None and "const" in node:
            kind = _json_type(node["const"])
        if kind is None and "enum" in node:
            kinds = {_json_type(v) for v in node["enum"]}
            kind = kinds.pop() if len(kinds) == 1 else None
        if kind in _SCALARS:
            return {"type": kind, **_kept(node)}
        if kind == "object":
            return self.object(node)
        if kind == "array":
            return self.array(node)
        return None

    def object(self, node: dict) -> dict:
        properties: dict[str, dict] = {}
        untyped: list[str] = []
        for name, sub in node.get("properties", {}).items():
            flat = self.node(sub)
            if flat is None:
                untyped.append(name)
            else:
                properties[name] = flat
        out: dict[str, Any] = {"type": "object", **_kept(node, ("title", "description")),
                               "properties": properties}
        required = [r for r in node.get("required", []) if r in properties
                    and "may be null" not in properties[r].get("description", "")]
        if required:
            out["required"] = required
        if untyped:
            note = f"not typed here (arrays of arrays): {', '.join(untyped)}"
            out["description"] = f"{out['description']} ({note})" if "description" in out else note
        return out

    def array(self, node: dict) -> dict | None:
        if "prefixItems" in node:
            items = [self.node(i) for i in node["prefixItems"]]
            types = {i.get("type") for i in items if i is not None}
            if None in items or len(types) != 1 or types & {"array", "object"}:
                return None
            item = {"type": types.pop()}
            n = len(items)
            return {"type": "array", "items": item, "minItems": n, "maxItems": n,
                    **_kept(node, ("title", "description"))}
        item = self.node(node.get("items", {}))
        if item is None or item.get("type") == "array" or "oneOf" in item:
            return None
        return {"type": "array", "items": item, **_kept(node)}

    def union(self, node: dict, alternatives: list[dict]) -> dict | None:
        """`X | None` as X (may be null); a union of objects as one object of all their
        fields; a union of numbers as a number."""
        options = [self.resolve(a) for a in alternatives]
        nullable = any(a.get("type") == "null" for a in options)
        options = [a for a in options if a.get("type") != "null"]
        outer = {k: v for k, v in node.items() if k not in ("anyOf", "oneOf", "discriminator")}
        if len(options) == 1:
            flat = self.node({**options[0], **outer})
        else:
            flats = [self.node(a) for a in options]
            if any(f is None for f in flats):
                return None
            kinds = {f["type"] for f in flats if f is not None and "type" in f}
            if kinds <= {"number", "integer"} and kinds:
                flat = {"type": "number", **_kept(outer)}
            elif kinds == {"string"}:
                flat = {"type": "string", **_kept(outer)}
            elif kinds == {"object"}:
                flat = _merge_objects([f for f in flats if f is not None], outer)
            else:
                return None
        if flat is not None and nullable:
            flat = _may_be_null(flat)
        return flat


def _merge_objects(objects: list[dict], outer: dict) -> dict:
    properties: dict[str, dict] = {}
    clashes: set[str] = set()
    for o in objects:
        for name, sub in o["properties"].items():
            seen = properties.get(name)
            if seen is None:
                properties[name] = {k: v for k, v in sub.items() if k not in ("const", "enum", "default")}
            elif seen.get("type") != sub.get("type"):
                clashes.add(name)
    for name in clashes:
        del properties[name]
    return {"type": "object", **_kept(outer, ("title", "description")), "properties": properties}


def _may_be_null(node: dict) -> dict:
    text = node.get("description", "")
    if "may be null" in text:
        return node
    return {**node, "description": f"{text} (may be null)" if text else "may be null"}


def _numeric_consts(alternatives: list[dict]) -> bool:
    return all(isinstance(a.get("const"), int | float) and not isinstance(a.get("const"), bool)
               for a in alternatives)


def _json_type(value: Any) -> str | None:
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, int):
        return "integer"
    if isinstance(value, float):
        return "number"
    if isinstance(value, str):
        return "string"
    return None


def _kept(node: dict, keys: tuple[str, ...] = _KEEP) -> dict:
    """The annotations and constraints worth keeping (all within the loader's subset)."""
    out = {k: node[k] for k in keys if k in node}
    if "default" in out and (out["default"] is None or isinstance(out["default"], list | dict)):
        del out["default"]  # an array default says nothing a reader needs
    return out
