"""Reading a sweep file (YAML or JSON) into a SweepSpec and its base mission's document, with
errors that name the file and the field, as mission files' do."""

from __future__ import annotations

import re
from pathlib import Path

from pydantic import ValidationError

from services.messages import MissionFileError, SweepSpec, format_validation_error, read_document

PRESET = re.compile(r"^[a-z0-9][a-z0-9-]*$")


def parse_sweep(data: object, source: str = "sweep") -> SweepSpec:
    if not isinstance(data, dict):
        raise MissionFileError(f"{source}: a sweep is a mapping of fields, got {type(data).__name__}")
    try:
        return SweepSpec.model_validate(data)
    except ValidationError as err:
        raise MissionFileError(f"{source}: " + "; ".join(format_validation_error(err))) from None


def preset_path(name: str) -> Path | None:
    from services.robot import MODELS_DIR

    path = MODELS_DIR / "missions" / f"{name}.yaml"
    return path if PRESET.match(name) and path.is_file() else None


def base_document(spec: SweepSpec, relative_to: Path | None, source: str = "sweep") -> dict:
    """The base mission's document: inline, a mission file (relative to the sweep file), or a
    preset of models/missions by its name."""
    if isinstance(spec.mission, dict):
        return dict(spec.mission)
    candidates = []
    if relative_to is not None:
        candidates.append(relative_to / spec.mission)
    preset = preset_path(spec.mission)
    if preset is not None:
        candidates.append(preset)
    for path in candidates:
        if path.is_file():
            data = read_document(path, "mission")
            if not isinstance(data, dict):
                raise MissionFileError(f"{source}: mission: {path} is not a mission (a mapping of fields)")
            return data
    raise MissionFileError(f"{source}: mission: no mission file {spec.mission!r}"
                           + (f" (looked in {relative_to})" if relative_to is not None else "")
                           + " and no preset of that name")


def load_sweep(path: str | Path) -> tuple[SweepSpec, dict]:
    p = Path(path)
    spec = parse_sweep(read_document(p, "sweep"), str(p))
    return spec, base_document(spec, p.parent, str(p))
