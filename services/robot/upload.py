"""Registering a model that was sent over the network (the API's `POST /robots`).

A model is a folder: one URDF, the mesh files it names, and optionally an SRDF beside it (the
pairs the collision check leaves out, services.collision.exclusions). An upload is written to a hidden
folder beside the others, loaded the way a mission will load it (a free-floating robot with a
`probe` frame), and only then renamed into place, atomically: a model that
does not load never becomes a name on the bus, and a half-written one is never seen.

Nothing in an upload may lead out of its folder: file names are plain relative paths, and the
URDF may name meshes only by such paths (no `package://`, no `file://`, no absolute path, no
`..`), each of which must be among the uploaded files.
"""

from __future__ import annotations

import os
import shutil
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from services.messages import MODEL_NAME

from ._loader import FILE_PATH, Robot, RobotModelError, known_models, model_dirs, robot_from, uploads_dir
from .urdf import UrdfError, check_robot, mesh_references

MAX_FILES = 64


@dataclass(frozen=True)
class UploadError(ValueError):
    """What is wrong with an upload: `field` names the part of the request (name, urdf,
    files.<path>), `conflict` is set when the name is taken."""

    field: str
    message: str
    conflict: bool = False

    def __str__(self) -> str:
        return f"{self.field}: {self.message}"


def _check_name(name: str) -> None:
    if not MODEL_NAME.match(name):
        raise UploadError("name", f"{name!r} is not a model name: lower-case letters, digits, '-' and "
                          "'_', starting with a letter or digit, at most 64 characters")
    if name in known_models() or any((root / name).exists() for root in model_dirs()):
        raise UploadError("name", f"a model {name!r} exists already (models are never replaced: "
                          "upload it under a new name)", conflict=True)


def _check_files(files: dict[str, bytes]) -> None:
    if len(files) > MAX_FILES:
        raise UploadError("files", f"{len(files)} files, at most {MAX_FILES}")
    for path in files:
        if not FILE_PATH.match(path) or any(part in (".", "..") for part in path.split("/")):
            raise UploadError(f"files.{path}", "not a plain relative file name (letters, digits, "
                              "'_', '-', '.', at most 4 folders deep, no '..')")
        if path.endswith((".urdf", ".srdf")):
            raise UploadError(f"files.{path}", "the URDF goes in `urdf` and the SRDF in `srdf`, "
                              "not among the files")


def _check_robot(text: str, field: str) -> None:
    """UploadError naming `field` unless the text is XML with a <robot> root."""
    try:
        check_robot(text, field)
    except UrdfError as err:
        raise UploadError(err.field, err.message) from None


def _mesh_references(urdf: str) -> tuple[str, ...]:
    """Every <mesh> filename of the URDF, anywhere in it; UploadError("urdf") as _check_robot."""
    try:
        return mesh_references(urdf, "urdf")
    except UrdfError as err:
        raise UploadError(err.field, err.message) from None


def _check_references(urdf: str, files: dict[str, bytes]) -> None:
    for ref in _mesh_references(urdf):
        if not FILE_PATH.match(ref) or any(part in (".", "..") for part in ref.split("/")):
            raise UploadError("urdf", f"mesh {ref!r}: an uploaded model names its meshes by paths "
                              "relative to its URDF (no package://, file://, absolute path or '..')")
        if ref not in files:
            raise UploadError("urdf", f"mesh {ref!r} is not among the uploaded files "
                              f"({sorted(files) or 'none'})")


def install_model(name: str, urdf: str, files: dict[str, bytes], srdf: str | None = None,
                  root: Path | None = None, check: Callable[[Robot], None] | None = None) -> Path:
    """Check, load and register a robot: its folder under `root` (uploads_dir()), or
    UploadError naming the field at fault. The URDF is written as `<name>.urdf`, the SRDF as
    `<name>.srdf`. `check`: what the layers above ask of a model (the collision check's
    exclusions, say), run on the staged robot; its ValueError is the SRDF's fault."""
    root = uploads_dir() if root is None else root
    _check_name(name)
    _check_files(files)
    _check_references(urdf, files)
    if srdf is not None:
        _check_robot(srdf, "srdf")
    root.mkdir(parents=True, exist_ok=True)
    staging = root / f".upload-{uuid.uuid4().hex}"
    try:
        staging.mkdir()
        for path, data in files.items():
            target = staging / path
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(data)
        urdf_path = staging / f"{name}.urdf"
        urdf_path.write_text(urdf)
        if srdf is not None:
            urdf_path.with_suffix(".srdf").write_text(srdf)
        try:
            robot = robot_from(urdf_path)
        except RobotModelError as err:
            # The SRDF's stowed pose is read with the robot: its faults are the SRDF's.
            at = "srdf" if str(err).startswith(str(urdf_path.with_suffix(".srdf"))) else "urdf"
            raise UploadError(at, str(err).replace(str(staging) + "/", "")) from None
        if check is not None:
            try:
                check(robot)
            except ValueError as err:
                raise UploadError("srdf", str(err).replace(str(staging) + "/", "")) from None
        final = root / name
        try:
            os.rename(staging, final)  # atomic; fails if a concurrent upload took the name
        except OSError:
            raise UploadError("name", f"a model {name!r} exists already", conflict=True) from None
        return final
    finally:
        shutil.rmtree(staging, ignore_errors=True)
