"""models/build_models.py regenerates exactly the committed URDFs and meshes."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.system  # runs the generator as a script

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "models"


def test_build_models_reproduces_the_committed_outputs(tmp_path: Path) -> None:
    # Run as `make models` does, as a script, but from another folder and into a scratch one.
    subprocess.run([sys.executable, str(MODELS / "build_models.py"), str(tmp_path)],
                   cwd=tmp_path, check=True, timeout=120)
    written = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file())
    # Every URDF and mesh, and the weak variant's copy of chaser.srdf (written by hand).
    assert written == sorted(
        p.relative_to(MODELS) for pattern in ("*/*.urdf", "*/meshes/*.glb", "chaser-weak/*.srdf")
        for p in MODELS.glob(pattern)
    )
    for rel in written:
        assert (tmp_path / rel).read_bytes() == (MODELS / rel).read_bytes(), rel
