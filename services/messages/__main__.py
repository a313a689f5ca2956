"""`python -m services.messages [OUT_DIR]`: write every message's JSON schema to OUT_DIR
(default docs/schemas) and the message tables of docs/messages.md."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from . import GATE_MODELS, MESSAGES, json_schema
from ._docs import BEGIN, END, message_tables, replace_between

DOC = Path(__file__).resolve().parents[2] / "docs" / "messages.md"


def write_schemas(out: Path) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, model in {**MESSAGES, **{m.__name__: m for m in GATE_MODELS.values()}}.items():
        p = out / f"{name}.schema.json"
        p.write_text(json.dumps(json_schema(model), indent=2, sort_keys=True) + "\n")
        paths.append(p)
    return paths


def with_message_tables(text: str) -> str:
    return replace_between(text, BEGIN, END, message_tables())


if __name__ == "__main__":
    for p in write_schemas(Path(sys.argv[1] if len(sys.argv) > 1 else "docs/schemas")):
        print(p)
    DOC.write_text(with_message_tables(DOC.read_text()))
    print(DOC)
