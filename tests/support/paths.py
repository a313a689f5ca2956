"""Where things are: the repository's root and the paper mission's file."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "models" / "missions" / "paper-circle.yaml"
