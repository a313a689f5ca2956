"""services/messages/_documents.py: a document from outside is read, or refused by name,
before anything recurses on it."""

from __future__ import annotations

import json
import sys
import threading

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from services.messages import MAX_DEPTH, DocumentError, MissionFileError, load_document, read_document
from services.messages._documents import MAX_VALUES, json_depth
from tests.support.hostile import hostile_document

TEXT = st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00")


@pytest.mark.parametrize("syntax", ["json", "yaml"])
@pytest.mark.parametrize("depth", [MAX_DEPTH + 1, 1000, 100_000])
def test_deep_nesting_is_refused_with_its_depth(syntax: str, depth: int) -> None:
    text = "[" * depth + "]" * depth
    with pytest.raises(DocumentError, match="nested") as err:
        load_document(text, syntax)  # type: ignore[arg-type]
    assert err.value.field == "(top level)"


@pytest.mark.parametrize("syntax", ["json", "yaml"])
def test_nesting_at_the_bound_is_read(syntax: str) -> None:
    text = '{"a": ' * (MAX_DEPTH - 1) + "[1]" + "}" * (MAX_DEPTH - 1)
    doc = load_document(text, syntax)  # type: ignore[arg-type]
    for _ in range(MAX_DEPTH - 1):
        doc = doc["a"]
    assert doc == [1]


def test_json_depth_leaves_out_brackets_in_strings() -> None:
    assert json_depth('{"a": "[[[[{{{{", "b": [["\\"]]]"]]}') == 3
    assert json_depth("") == 0
    assert json_depth('"\\ud800"') == 0


def test_deep_yaml_block_nesting_is_refused() -> None:
    text = "".join("  " * i + "a:\n" for i in range(200)) + "  " * 200 + "b: 1\n"
    with pytest.raises(DocumentError, match="nested more than"):
        load_document(text, "yaml")


def test_nothing_recurses_in_a_small_stack() -> None:
    """The bound holds where the stack is smallest: a worker thread of 256 KiB reads a
    100,000-deep document and is refused, with no RecursionError and no crash."""
    outcome: list[object] = []

    def read() -> None:
        for syntax in ("json", "yaml"):
            try:
                load_document("[" * 100_000 + "]" * 100_000, syntax)  # type: ignore[arg-type]
            except DocumentError as err:
                outcome.append(err.field)
            except BaseException as err:  # noqa: BLE001 - the failure this test looks for
                outcome.append(err)

    size = threading.stack_size(256 * 1024)
    try:
        t = threading.Thread(target=read)
        t.start()
        t.join()
    finally:
        threading.stack_size(size)
    assert outcome == ["(top level)", "(top level)"]


def test_a_recursive_alias_is_refused() -> None:
    with pytest.raises(DocumentError, match=r"\*x refers to a node that contains it"):
        load_document("a: &x [1, *x]", "yaml")
    assert load_document("a: &x [1]\nb: *x", "yaml") == {"a": [1], "b": [1]}  # a plain alias reads


def test_an_alias_bomb_is_refused_by_its_size() -> None:
    lines = ["l0: &l0 [x, x, x, x, x, x, x, x, x, x]"]
    lines += [f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * 10)}]" for i in range(1, 9)]
    with pytest.raises(DocumentError, match=f"more than {MAX_VALUES} values"):
        load_document("\n".join(lines), "yaml")


@pytest.mark.parametrize("syntax", ["json", "yaml"])
def test_a_key_twice_is_refused(syntax: str) -> None:
    with pytest.raises(DocumentError, match="'preset' appears twice"):
        load_document('{"preset": "a", "preset": "b"}', syntax)  # type: ignore[arg-type]


@pytest.mark.parametrize("syntax", ["json", "yaml"])
def test_an_integer_past_the_digit_limit_is_refused(syntax: str) -> None:
    digits = sys.get_int_max_str_digits() + 1
    with pytest.raises(DocumentError, match="digits"):
        load_document('{"a": ' + "9" * digits + "}", syntax)  # type: ignore[arg-type]


@pytest.mark.parametrize(("text", "field", "what"), [
    ('{"name": "a\\u0000b"}', "name", "a NUL character at position 1"),
    ('{"trajectory": [{"name": "\\ud800"}]}', "trajectory[0].name", "a lone surrogate at position 0"),
    ('{"x": {"\\udfff": 1}}', "x", "a key holds"),
])
def test_strings_no_field_can_hold_are_named(text: str, field: str, what: str) -> None:
    for syntax in ("json", "yaml"):
        with pytest.raises(DocumentError) as err:
            load_document(text, syntax)  # type: ignore[arg-type]
        assert err.value.field == field
        assert what in err.value.message
        assert str(err.value).startswith(f"{field}: ")


def test_infinity_and_nan_stay_numbers_in_json() -> None:
    """They are valid for the fields that take them (realtime_factor: inf); the fields say no."""
    doc = load_document('{"a": Infinity, "b": -Infinity, "c": NaN, "d": 1e999}', "json")
    assert doc["a"] == float("inf") and doc["b"] == float("-inf") and doc["d"] == float("inf")
    assert doc["c"] != doc["c"]


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(syntax=st.sampled_from(["json", "yaml"]), data=st.data())
def test_any_hostile_document_is_read_or_refused_by_name(syntax: str, data: st.DataObject) -> None:
    text = data.draw(hostile_document(syntax))
    try:
        doc = load_document(text, syntax)  # type: ignore[arg-type]
    except DocumentError as err:
        assert err.field and err.message and "Traceback" not in str(err)
        return
    # What is read is plain data that a JSON encoder and pydantic can take.
    json.dumps(doc, allow_nan=True)


@settings(max_examples=200, deadline=None)
@given(doc=st.recursive(st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False)
                        | st.text(alphabet=TEXT),
                        lambda kids: st.lists(kids, max_size=4)
                        | st.dictionaries(st.text(alphabet=TEXT, max_size=5), kids, max_size=4),
                        max_leaves=30))
def test_a_plain_document_reads_the_same_in_both_syntaxes(doc: object) -> None:
    assert load_document(json.dumps(doc), "json") == doc
    assert load_document(yaml.safe_dump(doc), "yaml") == doc


def test_a_mission_file_names_itself_and_the_problem(tmp_path) -> None:
    bad = tmp_path / "deep.yaml"
    bad.write_text("trajectory: " + "[" * 5000 + "]" * 5000)
    with pytest.raises(MissionFileError, match=rf"^{bad}: nested more than {MAX_DEPTH}"):
        read_document(bad)
    binary = tmp_path / "binary.json"
    binary.write_bytes(b'{"id": "\xff"}')
    with pytest.raises(MissionFileError, match=rf"^{binary}: not UTF-8 text"):
        read_document(binary)
