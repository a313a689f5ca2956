"""services/settings.py: every FLYALONG_* variable, typed, read in that one module; the docs'
tables are its own."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from services.registry import SERVICES as REGISTERED
from services.settings import BLOCK, DEFAULTS, Settings, SettingsError, docs, table, variable, with_tables
from tests.support.paths import ROOT

# Read where they are until their own change converts them to Settings.
ALLOWED = {"services/settings.py": "the one reader"}
SCANNED = ("services", "bench", "models", "scripts")


def _named(node: ast.AST) -> bool:
    """Whether an expression spells a FLYALONG_ name: "FLYALONG_X", f"FLYALONG_{x}", "FLYALONG_" + x."""
    if isinstance(node, ast.Constant):
        return isinstance(node.value, str) and node.value.startswith("FLYALONG_")
    if isinstance(node, ast.JoinedStr):
        return bool(node.values) and _named(node.values[0])
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add):
        return _named(node.left)
    return False


def _environment(node: ast.AST) -> bool:
    """os.environ, or a mapping that stands for it by name (`env`, `environ`)."""
    if isinstance(node, ast.Attribute):
        return node.attr == "environ"
    return isinstance(node, ast.Name) and node.id in ("env", "environ")


def environment_reads(source: str) -> list[int]:
    """The lines that read a FLYALONG_ variable: by its name from any mapping, or by a name
    computed at run time from the environment (`os.environ.get(name)`, `os.getenv(name)`)."""
    lines = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Call) and node.args:
            f, key = node.func, node.args[0]
            computed = not isinstance(key, ast.Constant)
            if isinstance(f, ast.Attribute) and f.attr in ("get", "pop", "setdefault"):
                if _named(key) or (computed and _environment(f.value)):
                    lines.append(node.lineno)
            elif getattr(f, "attr", getattr(f, "id", None)) == "getenv" and (_named(key) or computed):
                lines.append(node.lineno)
        elif isinstance(node, ast.Subscript) and isinstance(node.ctx, ast.Load):
            if _named(node.slice) or (_environment(node.value) and not isinstance(node.slice, ast.Constant)):
                lines.append(node.lineno)
        elif isinstance(node, ast.Compare) and _named(node.left):
            if any(isinstance(op, ast.In | ast.NotIn) for op in node.ops):
                lines.append(node.lineno)
    return lines


@pytest.mark.parametrize("source", [
    'os.environ.get("FLYALONG_X")', 'os.environ["FLYALONG_X"]', 'os.getenv("FLYALONG_X", "1")',
    'getenv("FLYALONG_X")', 'env.get("FLYALONG_X")', 'env["FLYALONG_X"]', '"FLYALONG_X" in os.environ',
    '"FLYALONG_X" not in env', 'env.get(f"FLYALONG_{name}_PORT")', 'os.environ.get("FLYALONG_" + n)',
    'os.environ.get(variable)', 'os.environ[name]', 'os.getenv(name)', 'environ.pop("FLYALONG_X")',
    "def f(env):\n    return env.get('FLYALONG_X') or 1",
])
def test_a_read_is_found_in_any_spelling(source: str):
    assert environment_reads(source)


def test_writing_a_childs_environment_is_no_read():
    assert not environment_reads('env = {**os.environ, "FLYALONG_PREFIX": p}\nenv["FLYALONG_X"] = "1"\n'
                                 'os.environ.setdefault("RAY_X", "1")\nos.environ.get("RAY_ADDRESS")\n'
                                 'raise ValueError(f"FLYALONG_CONFIG={path}: cannot read")')


def test_flyalong_variables_are_read_only_in_the_settings():
    found = [f"{path.relative_to(ROOT)}:{line}"
             for folder in SCANNED for path in sorted((ROOT / folder).rglob("*.py"))
             if "__pycache__" not in path.parts and str(path.relative_to(ROOT)) not in ALLOWED
             for line in environment_reads(path.read_text(encoding="utf-8"))]
    assert not found, f"read FLYALONG_ variables through services.settings.Settings: {found}"


def test_the_docs_tables_are_the_settings_own():
    blocks = {doc.name: [m["names"].split() for m in BLOCK.finditer(doc.read_text(encoding="utf-8"))]
              for doc in docs()}
    assert [] in blocks["configuration.md"], "docs/configuration.md lists every variable"
    for doc in docs():
        text = doc.read_text(encoding="utf-8")
        assert with_tables(text) == text, f"{doc.name}: run python -m services.settings --write"


def test_the_table_has_a_row_a_field_each_with_what_it_does():
    rows = table().splitlines()[2:]
    assert [r.split("`")[1] for r in rows] == [variable(name) for name in Settings.model_fields]
    assert all(info.description for info in Settings.model_fields.values())
    with pytest.raises(KeyError, match="NOPE"):
        table(["NOPE"])
    with pytest.raises(KeyError, match="NOPE"):
        variable("NOPE")


def test_every_service_has_its_niceness():
    assert {f"NICE_{name.upper()}" for name in REGISTERED} <= set(Settings.model_fields)


def test_nothing_set_is_the_defaults():
    s = Settings.from_env({})
    assert s == DEFAULTS
    assert (s.API_PORT, s.VIEWER_PORT, s.FOXGLOVE_PORT, s.PLAYBACK_PORT) == (8000, 8080, 8765, 0)
    assert (s.DATA, s.RECORDINGS, s.ZENOH_MODE, s.API_TOKEN) == (Path("var"), Path("recordings"), None, None)
    assert (s.MAX_STEPS, s.KINEMATICS_SLOTS, s.SWEEP_BUS_TIMEOUT) == (20_000_000, 4, 2.0)


def test_values_are_typed():
    s = Settings.from_env({"FLYALONG_API_PORT": "9001", "FLYALONG_SWEEP_BUS_TIMEOUT": "0.5",
                           "FLYALONG_ZENOH_MODE": "client", "FLYALONG_DATA": "~/flyalong",
                           "FLYALONG_SUPERVISOR_PID": "42", "FLYALONG_OTHER": "x"})
    assert (s.API_PORT, s.SWEEP_BUS_TIMEOUT, s.ZENOH_MODE, s.SUPERVISOR_PID) == (9001, 0.5, "client", 42)
    assert s.DATA == Path("~/flyalong").expanduser()


def test_empty_is_unset_but_for_the_endpoints():
    s = Settings.from_env({"FLYALONG_API_PORT": "", "FLYALONG_API_HOST": "", "FLYALONG_DATA": "",
                           "FLYALONG_API_TOKEN": "", "FLYALONG_ZENOH_CONNECT": ""})
    assert (s.API_PORT, s.API_HOST, s.DATA, s.API_TOKEN) == (8000, "127.0.0.1", Path("var"), None)
    assert s.ZENOH_CONNECT == ""  # set but empty: connect nowhere


def test_a_secret_stays_out_of_the_settings_repr():
    s = Settings.from_env({"FLYALONG_API_TOKEN": "s3cret", "FLYALONG_ZENOH_PASSWORD": "pw-7"})
    assert s.API_TOKEN is not None and s.API_TOKEN.get_secret_value() == "s3cret"
    assert "s3cret" not in repr(s) and "pw-7" not in repr(s)


@pytest.mark.parametrize(("name", "value", "says"), [
    ("FLYALONG_KINEMATICS_SLOTS", "four", "expected an integer, got 'four'"),
    ("FLYALONG_SWEEP_BUS_TIMEOUT", "soon", "expected a number, got 'soon'"),
    ("FLYALONG_ZENOH_MODE", "mesh", "expected peer, client or router, got 'mesh'"),
    ("FLYALONG_API_MAX_WAITING", "0", "must be at least 1, got 0"),
    ("FLYALONG_VIEWER_PORT", "http", "expected a port number, got 'http'"),
    ("FLYALONG_VIEWER_PORT", "65536", r"65536 is not a port number \(0-65535; 0: any free one\)"),
    ("FLYALONG_MAX_STEPS", "", "expected an integer, got ''"),
])
def test_a_bad_value_is_an_error_naming_the_variable(name: str, value: str, says: str):
    with pytest.raises(SettingsError, match=f"^{name}: {says}$"):
        Settings.from_env({name: value})


def test_every_bad_value_is_named():
    with pytest.raises(SettingsError) as err:
        Settings.from_env({"FLYALONG_API_PORT": "x", "FLYALONG_MAX_STATES": "many"})
    assert "FLYALONG_API_PORT: " in str(err.value) and "FLYALONG_MAX_STATES: " in str(err.value)
    assert isinstance(err.value, ValueError)


def test_the_environment_is_read_at_each_call(monkeypatch):
    monkeypatch.setenv("FLYALONG_API_PORT", "9001")
    assert Settings.from_env().API_PORT == 9001
    monkeypatch.setenv("FLYALONG_API_PORT", "9002")
    assert Settings.from_env().API_PORT == 9002 == Settings().API_PORT  # pydantic-settings' own way
    assert Settings.from_env({}).API_PORT == 8000  # a mapping given: the process's is not read
