"""Reading mission files (YAML or JSON) into a MissionSpec, with errors that name the field."""

from __future__ import annotations

from pathlib import Path

from pydantic import ValidationError

from ._documents import DocumentError, load_document
from ._errors import MissionError
from ._mission import MissionSpec


class MissionFileError(MissionError):
    """A mission that cannot be read; the message names the file and each bad field."""

    reason = "invalid"


def _field_path(loc: tuple) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "(top level)"


def format_validation_error(err: ValidationError) -> list[str]:
    lines = []
    for e in err.errors():
        # Tagged-union members add their tag to the path ("trajectory[1].circle.radius"):
        # keep it, it says which segment kind was being read.
        msg = e["msg"].removeprefix("Value error, ")
        lines.append(f"{_field_path(e['loc'])}: {msg}")
    return lines


def parse_mission(data: object, source: str = "mission") -> MissionSpec:
    if data is None:
        raise MissionFileError(f"{source}: the mission is empty")
    if not isinstance(data, dict):
        raise MissionFileError(f"{source}: a mission is a mapping of fields, got {type(data).__name__}")
    try:
        return MissionSpec.model_validate(data)
    except ValidationError as err:
        lines = format_validation_error(err)
        raise MissionFileError(f"{source}: " + "; ".join(lines)) from None


def read_document(path: str | Path, what: str = "mission") -> object:
    """A YAML (or, by its suffix, JSON) file's content; MissionFileError naming the file."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise MissionFileError(f"{p}: no such {what} file") from None
    except OSError as err:
        raise MissionFileError(f"{p}: cannot read ({err.strerror})") from None
    except UnicodeDecodeError as err:
        raise MissionFileError(f"{p}: not UTF-8 text ({err.reason} at byte {err.start})") from None
    try:
        return load_document(text, "json" if p.suffix == ".json" else "yaml")
    except DocumentError as err:
        raise MissionFileError(f"{p}: {err.detail}") from None


def load_mission(path: str | Path) -> MissionSpec:
    return parse_mission(read_document(path), str(Path(path)))


def merge_overrides(base: dict, overrides: dict) -> dict:
    """Overrides onto a mission document: mappings merge key by key, anything else (lists
    included) replaces what was there."""
    out = dict(base)
    for key, value in overrides.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge_overrides(out[key], value)
        else:
            out[key] = value
    return out
