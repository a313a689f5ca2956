"""Field paths into a mission document, written as error messages write them:
`initial.joints_deg[1]`, `target.pose.position[0]`, `trajectory[1].radius`."""

from __future__ import annotations

import re
from dataclasses import dataclass

TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)|\[(\d+)\]|(\.)")


class PathError(ValueError):
    pass


def parse(path: str) -> list[str | int]:
    """The steps of `path`: field names and list indices."""
    steps: list[str | int] = []
    pos, after_dot = 0, True
    for m in TOKEN.finditer(path):
        if m.start() != pos:
            break
        name, index, dot = m.groups()
        if dot:
            if after_dot:
                break
            after_dot = True
        elif name is not None:
            if not after_dot:
                break
            steps.append(name)
            after_dot = False
        else:
            if after_dot:
                break
            steps.append(int(index))
        pos = m.end()
    if pos != len(path) or after_dot or not steps:
        raise PathError(f"not a field path (like trajectory[1].radius): {path!r}")
    return steps


@dataclass(frozen=True)
class Found:
    container: dict | list
    key: str | int
    value: object


def locate(doc: dict, path: str) -> Found:
    """Where `path` points in `doc`. A segment's kind may be named after its index
    (`trajectory[1].circle.radius`, as validation errors say it): it must be that segment's."""
    steps = parse(path)
    node: object = doc
    where = ""
    i = 0
    while i < len(steps):
        step = steps[i]
        if isinstance(step, int):
            if not isinstance(node, list):
                raise PathError(f"{where or '(top level)'} is not a list")
            if step >= len(node):
                raise PathError(f"{where} has {len(node)} items: no [{step}]")
            container, key = node, step
            where += f"[{step}]"
        else:
            if not isinstance(node, dict):
                raise PathError(f"{where or '(top level)'} has no fields")
            if step not in node and isinstance(node.get("type"), str) and step != node["type"] \
                    and i + 1 < len(steps) and where.endswith("]"):
                raise PathError(f"{where} is a {node['type']} segment, not a {step}")
            if step not in node and node.get("type") == step:
                i += 1  # the segment's kind, as in validation messages: skip it
                where += f".{step}"
                continue
            if step not in node:
                known = ", ".join(sorted(k for k in node if not isinstance(node[k], str)))
                raise PathError(f"{where + '.' if where else ''}{step}: no such field"
                                + (f" (there: {known})" if known else ""))
            container, key = node, step
            where += f".{step}" if where else step
        node = container[key]  # type: ignore[index]
        i += 1
    return Found(container, key, node)  # type: ignore[possibly-undefined]


def numeric(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)
