"""bench/kinematics.py's reference evaluation, compiled (reference.cpp): built the first time
into build/bench-reference with native/build.py's `build()` (the same pin wheel and compiler
flags as the core, native/extension.cmake), then loaded from there until a source changes.

    from reference import load   # (bench/ on the path; tests: bench.reference)
    ref = load().Reference(model, frame_id, q)
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import pinocchio  # noqa: F401  (registers the converters the extension's arguments go through)

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
BUILD = ROOT / "build" / "bench-reference"
DEST = BUILD / "lib"
SOURCES = [HERE / "reference.cpp", HERE / "CMakeLists.txt", ROOT / "native" / "extension.cmake",
           ROOT / "native" / "lu6.hpp"]


def _module(path: Path, name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _built() -> Path | None:
    """The built extension, if it is newer than every source."""
    found = sorted(DEST.glob("_reference*.so"))
    if not found:
        return None
    newest = max(p.stat().st_mtime for p in SOURCES)
    return found[0] if found[0].stat().st_mtime >= newest else None


def load() -> ModuleType:
    """The compiled reference evaluation's module, built first if it is missing or stale."""
    if "_reference" in sys.modules:
        return sys.modules["_reference"]
    path = _built()
    if path is None:
        _module(ROOT / "native" / "build.py", "flyalong_native_build").build(
            HERE, BUILD, DEST, quiet=True)
        path = _built()
        if path is None:
            raise RuntimeError(f"bench/reference: the build left no _reference*.so in {DEST}")
    module = _module(path, "_reference")
    sys.modules["_reference"] = module
    return module
