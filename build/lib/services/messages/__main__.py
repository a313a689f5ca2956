"""`python -m services.messages OUT_DIR`: write every message's JSON schema to OUT_DIR."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from . import MESSAGES, json_schema


def write_schemas(out: Path) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, model in MESSAGES.items():
        p = out / f"{name}.schema.json"
        p.write_text(json.dumps(json_schema(model), indent=2, sort_keys=True) + "\n")
        paths.append(p)
    return paths


if __name__ == "__main__":
    for p in write_schemas(Path(sys.argv[1] if len(sys.argv) > 1 else "docs/schemas")):
        print(p)
