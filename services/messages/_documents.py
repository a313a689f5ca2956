"""Reading a JSON or YAML document that came from outside (a request body, a mission or sweep
file), bounded before anything recurses on it.

Python's `json` and PyYAML's composer recurse once per level of nesting, so a body of 10^5
nested arrays would end in a RecursionError (or, in a thread with a small stack, worse). Here:
- JSON's depth is measured by a linear scan before it is parsed; YAML's composer counts its
  depth as it goes and stops at the bound;
- duplicate keys, a recursive YAML alias, a document of more than `MAX_VALUES` values (a YAML
  alias bomb expands to that many), an integer past Python's digit limit, a lone surrogate or
  a NUL character in any string are refused, each naming where it is.
Every refusal is a `DocumentError` (a `MissionError`, reason `invalid`) with `field`: the path
of the value at fault, as validation errors name fields (`trajectory[1].name`).
"""

from __future__ import annotations

import json
import re
from typing import Literal

import numpy as np
import yaml

from ._errors import MissionError

MAX_DEPTH = 64  # a mission is at most ~6 levels deep; a sweep's inline mission adds ~3
MAX_VALUES = 1_000_000  # values in the whole document, containers and scalars together
_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"', re.DOTALL)
_NOT_BRACKETS = bytes(b for b in range(256) if b not in b"[]{}")
_BAD_CHAR = re.compile("[\x00\ud800-\udfff]")

Syntax = Literal["json", "yaml"]


class DocumentError(MissionError):
    """A document that cannot be read as data; `field` says where (`(top level)` for the whole)."""

    def __init__(self, detail: str, field: str = "(top level)") -> None:
        super().__init__(detail if field == "(top level)" else f"{field}: {detail}")
        self.field = field
        self.message = detail


def _path(parts: list[object]) -> str:
    out = ""
    for part in parts:
        out += f"[{part}]" if isinstance(part, int) else ("." if out else "") + str(part)
    return out or "(top level)"


def json_depth(text: str) -> int:
    """How deeply the brackets of a JSON text nest, strings left out; linear, no recursion."""
    raw = _STRING.sub(b'""', text.encode("utf-8", "surrogatepass"))
    brackets = np.frombuffer(raw.translate(None, _NOT_BRACKETS), np.uint8)
    if not len(brackets):
        return 0
    steps = np.where((brackets == ord("[")) | (brackets == ord("{")), 1, -1)
    return int(np.cumsum(steps).max())


def _no_duplicates(pairs: list[tuple[str, object]]) -> dict:
    out: dict = {}
    for key, value in pairs:
        if key in out:
            raise DocumentError(f"the key {key!r} appears twice in one mapping")
        out[key] = value
    return out


def _load_json(text: str) -> object:
    depth = json_depth(text)
    if depth > MAX_DEPTH:
        raise DocumentError(f"nested {depth} levels deep, at most {MAX_DEPTH}")
    try:
        return json.loads(text, object_pairs_hook=_no_duplicates)
    except json.JSONDecodeError as err:
        raise DocumentError(f"not valid JSON: {err}") from None
    except DocumentError:
        raise
    except (ValueError, RecursionError) as err:  # an int past sys.get_int_max_str_digits()
        raise DocumentError(f"not valid JSON: {err}") from None


class BoundedLoader(yaml.SafeLoader):
    """PyYAML's safe loader with a bound on nesting, no recursive aliases and no duplicate keys."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0
        self._open: set[str] = set()  # anchors whose node is being composed

    def compose_node(self, parent, index):  # type: ignore[no-untyped-def]
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent):
            if event.anchor in self._open:  # PyYAML would build a list that contains itself
                raise DocumentError(f"the alias *{event.anchor} refers to a node that contains it")
            return super().compose_node(parent, index)
        if isinstance(event, yaml.ScalarEvent):
            return super().compose_node(parent, index)
        # A collection: one level, as a JSON bracket is.
        self._depth += 1
        if self._depth > MAX_DEPTH:
            raise DocumentError(f"nested more than {MAX_DEPTH} levels deep "
                                f"(line {event.start_mark.line + 1})")
        anchor = event.anchor
        if anchor is not None:
            self._open.add(anchor)
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1
            self._open.discard(anchor)  # type: ignore[arg-type]

    def construct_mapping(self, node, deep=False):  # type: ignore[no-untyped-def]
        seen = set()
        for key_node, _ in node.value:
            if isinstance(key_node, yaml.ScalarNode):
                key = key_node.value
                if key in seen and key != "<<":
                    mark = key_node.start_mark
                    raise DocumentError(f"the key {key!r} appears twice in one mapping "
                                        f"(line {mark.line + 1})")
                seen.add(key)
        return super().construct_mapping(node, deep)


def _load_yaml(text: str) -> object:
    try:
        return yaml.load(text, Loader=BoundedLoader)  # noqa: S506 - a SafeLoader
    except DocumentError:
        raise
    except yaml.YAMLError as err:
        raise DocumentError(f"not valid YAML: {err}") from None
    except (ValueError, RecursionError) as err:  # an int past Python's digit limit
        raise DocumentError(f"not valid YAML: {err}") from None


def check_document(doc: object) -> None:
    """Refuse what no field can hold (a NUL, a lone surrogate) and a document past MAX_VALUES
    values; iterative, so a shared subtree (a YAML alias) is counted each time it is used."""
    stack: list[tuple[object, list[object]]] = [(doc, [])]
    count = 0
    while stack:
        value, where = stack.pop()
        count += 1
        if count > MAX_VALUES:
            raise DocumentError(f"more than {MAX_VALUES} values (a YAML alias expands each time "
                                "it is used)")
        if isinstance(value, str):
            bad = _BAD_CHAR.search(value)
            if bad is not None:
                what = "a NUL character" if bad.group() == "\x00" else "a lone surrogate"
                raise DocumentError(f"{what} at position {bad.start()} of the text", _path(where))
        elif isinstance(value, dict):
            for key, item in value.items():
                if isinstance(key, str) and _BAD_CHAR.search(key):
                    raise DocumentError("a key holds a NUL character or a lone surrogate",
                                        _path(where))
                stack.append((item, [*where, key]))
        elif isinstance(value, list):
            stack.extend((item, [*where, i]) for i, item in enumerate(value))


def load_document(text: str, syntax: Syntax) -> object:
    """The data of a JSON or YAML text from outside, or DocumentError naming what is wrong."""
    doc = _load_json(text) if syntax == "json" else _load_yaml(text)
    check_document(doc)
    return doc
