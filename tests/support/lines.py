"""Stream lines changed at random: what hypothesis draws (EDITS) and the line an edit makes of
a mission's line (edited), for the compiled readers checked against pydantic."""

from __future__ import annotations

import re

from hypothesis import strategies as st

ID = "paper-short"  # the short paper mission: the mission_id its lines carry
TOKEN = re.compile(rb'-?\d[\d.eE+-]*|"[^"]*"|true|false|null')
ODD = [b"0", b"-0", b"1", b"-1", b"1.5", b"1E5", b"2e-3", b"1e400", b"-1e400", b"1e-400", b"01",
       b"1.", b".5", b"-", b"1e", b'"x"', b'"1.0"', b'"NaN"', b"true", b"false", b"null", b"[]",
       b"[1,2,3]", b"[1,2,3,4]", b"{}", b"123456789012345678", b"9007199254740993", b"0.9999999",
       b"0.99999999", b'"paper-short"', b'"Paper"', b'"a\\u0062"', '"é"'.encode(), b'"a b"',
       b"NaN", b"Infinity"]
EDITS = st.one_of(
    st.tuples(st.just("token"), st.integers(0, 10**6), st.sampled_from(ODD)),
    st.tuples(st.just("float"), st.integers(0, 10**6),
              st.floats(allow_nan=False, allow_infinity=False).map(lambda x: repr(x).encode())),
    st.tuples(st.just("delete"), st.integers(0, 10**6), st.integers(1, 12)),
    st.tuples(st.just("insert"), st.integers(0, 10**6), st.sampled_from(list(b' ,:{}[]"0-e.\\\n'))),
    st.tuples(st.just("repeat"), st.integers(0, 10**6), st.integers(1, 80)),
)


def edited(line: bytes, edit: tuple) -> tuple[bytes, bool]:
    """The line changed by `edit`; True when a float field's number is replaced by a float
    (not `seq`'s: an int field, where pydantic takes 5.0 and the reader declines it)."""
    kind, at, what = edit
    if kind in ("token", "float"):
        tokens = list(TOKEN.finditer(line))
        m = tokens[at % len(tokens)]
        number = kind == "float" and m.group().lstrip(b"-")[:1].isdigit() \
            and not line[:m.start()].endswith(b'"seq":')
        return line[:m.start()] + what + line[m.end():], number
    at %= len(line)
    if kind == "delete":
        return line[:at] + line[at + what:], False
    if kind == "insert":
        return line[:at] + bytes([what]) + line[at:], False
    return line[:at] + line[at:at + what] + line[at:], False
