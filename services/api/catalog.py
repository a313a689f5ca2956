"""What the API offers to build missions from: the robots of models/ and the mission presets of
models/missions/."""

from __future__ import annotations

import copy
import re
from functools import lru_cache
from pathlib import Path

import yaml

from services.messages import MissionFileError, MissionSpec, load_mission
from services.robot import MODELS_DIR, Robot, RobotModelError, known_models, load_robot, model_dirs

from .submission import work

NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


def presets_dir() -> Path:
    return MODELS_DIR / "missions"


def preset_names() -> list[str]:
    return sorted(p.stem for p in presets_dir().glob("*.yaml") if NAME.match(p.stem))


def preset_document(name: str) -> dict | None:
    """The preset's YAML as a mapping (what overrides are merged onto), None if no such preset."""
    if not NAME.match(name):
        return None
    path = presets_dir() / f"{name}.yaml"
    try:
        mtime = path.stat().st_mtime_ns
    except OSError:
        return None
    data = _parsed(path, mtime)
    return copy.deepcopy(data) if isinstance(data, dict) else None


@lru_cache(maxsize=64)
def _parsed(path: Path, mtime_ns: int) -> object:
    # Parsed once per version of the file: YAML parsing is most of a preset POST's time.
    return yaml.load(path.read_text(), Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))


def preset(name: str) -> MissionSpec | None:
    if preset_document(name) is None:
        return None
    try:
        return load_mission(presets_dir() / f"{name}.yaml")
    except MissionFileError:
        return None


def preset_duration(spec: MissionSpec) -> float:
    return work(spec).duration


def _model_folder(name: str) -> Path | None:
    """The folder of a registered model (models/ first, then the uploaded ones)."""
    if not NAME.match(name):
        return None
    return next((root / name for root in model_dirs() if (root / name).is_dir()), None)


def robot_names() -> list[str]:
    return [n for n in known_models() if robot(n) is not None]


@lru_cache(maxsize=32)
def _robot(name: str, mtime_ns: int) -> Robot | None:
    try:
        return load_robot(name)
    except RobotModelError:
        return None  # not a free-floating robot with a probe (the target, say)


def robot(name: str) -> Robot | None:
    folder = _model_folder(name)
    if folder is None:
        return None
    urdfs = list(folder.glob("*.urdf"))
    if len(urdfs) != 1:
        return None
    return _robot(name, urdfs[0].stat().st_mtime_ns)
