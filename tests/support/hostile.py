"""Hostile documents, as hypothesis strategies: what a client (or a file) may send that is no
mission at all. Each is text in a syntax (JSON or YAML), built without recursion, so a depth of
10^5 costs nothing to make."""

from __future__ import annotations

import json

from hypothesis import strategies as st

PAPER = {"preset": "paper-circle"}


def _nested(depth: int, kind: str, syntax: str) -> str:
    if kind == "array":
        return "[" * depth + "]" * depth
    if syntax == "json":
        return '{"a":' * depth + "1" + "}" * depth
    return "{a: " * depth + "1" + "}" * depth


def _number(kind: str, digits: int) -> str:
    return {"int": "9" * digits, "negative": "-" + "9" * digits, "exponent": f"1e{digits}",
            "tiny": f"1e-{digits}", "nan": "NaN", "inf": "Infinity", "-inf": "-Infinity",
            "fraction": "0." + "1" * digits}[kind]


@st.composite
def hostile_value(draw: st.DrawFn, syntax: str) -> str:
    """One value's text: deep, long, huge, non-finite, or a string no field can hold."""
    kind = draw(st.sampled_from(["deep", "long", "number", "surrogate", "nul", "control", "text"]))
    if kind == "deep":
        depth = draw(st.one_of(st.integers(1, 200), st.sampled_from([500, 1000, 20_000, 100_000])))
        return _nested(depth, draw(st.sampled_from(["array", "object"])), syntax)
    if kind == "long":
        return json.dumps("x" * draw(st.sampled_from([1000, 100_000, 500_000])))
    if kind == "number":
        return _number(draw(st.sampled_from(["int", "negative", "exponent", "tiny", "nan", "inf",
                                             "-inf", "fraction"])),
                       draw(st.sampled_from([1, 20, 309, 400, 4300, 4301, 10_000])))
    if kind == "surrogate":
        return '"a\\ud800b"' if draw(st.booleans()) else '"\\udfff"'
    if kind == "nul":
        return '"a\\u0000b"'
    if kind == "control":
        return '"\\u0007\\u001b[31m"'
    return json.dumps(draw(st.text(max_size=50)))


@st.composite
def hostile_document(draw: st.DrawFn, syntax: str = "json") -> str:
    """A whole document: a hostile value alone, at a field of a real mission or sweep, as a
    key, or with a key twice."""
    value = draw(hostile_value(syntax))
    where = draw(st.sampled_from(["alone", "preset", "override", "field", "segment", "key",
                                  "duplicate", "sweep"]))
    if where == "alone":
        return value
    if where == "preset":
        return f'{{"preset": {value}}}'
    if where == "override":
        field = draw(st.sampled_from(["name", "realtime_factor", "robot", "state_rate_hz", "id"]))
        return f'{{"preset": "paper-circle", "overrides": {{"{field}": {value}}}}}'
    if where == "field":
        field = draw(st.sampled_from(["id", "name", "robot", "trajectory", "control", "initial"]))
        return f'{{"id": "hostile", "{field}": {value}}}'
    if where == "segment":
        field = draw(st.sampled_from(["type", "duration", "radius", "waypoints", "max_speed"]))
        return f'{{"id": "hostile", "trajectory": [{{"type": "hold", "{field}": {value}}}]}}'
    if where == "key":
        key = draw(st.sampled_from(['"\\ud800"', '"a\\u0000"', json.dumps("k" * 10_000)]))
        return f'{{{key}: {value}}}'
    if where == "duplicate":
        return f'{{"preset": "paper-circle", "preset": {value}}}'
    return f'{{"mission": "paper-circle", "runs": {value}}}'


CONTENT_TYPES = ["application/json", "application/yaml", "text/yaml", "application/x-yaml",
                 "application/merge-patch+json", "text/plain", "application/xml",
                 "multipart/form-data; boundary=x", "application/json; charset=latin-1", ""]
