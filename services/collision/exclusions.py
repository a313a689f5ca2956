"""The body pairs a robot's model folder says not to monitor (SRDF `disable_collisions`).

The file sits beside the URDF with the same stem (`models/chaser/chaser.srdf`). Only the
`disable_collisions` elements are read; each names two links and a reason. Two reasons are
accepted, because each can be checked against the model (tests/test_collision_model.py does):

- `Adjacent`: a joint connects the two links, so their shapes meet at that joint by design;
- `Always`: the two links' shapes are in contact at every configuration.

Anything else (MoveIt's `Never`, `Default`, a typo) is refused: an exclusion must be a fact
of the model, not a guess that a pair is harmless.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from services.robot import UrdfError, read_srdf

REASONS = ("Adjacent", "Always")


class ExclusionFileError(ValueError):
    """An exclusion file that cannot be used; the message names the file and the entry."""


@dataclass(frozen=True)
class Exclusion:
    a: str
    b: str
    reason: str

    @property
    def links(self) -> frozenset[str]:
        return frozenset((self.a, self.b))


def exclusion_file(urdf: Path) -> Path:
    """Where a robot's exclusions live: the URDF's own name with the suffix .srdf."""
    return urdf.with_suffix(".srdf")


def read_exclusions(path: Path, links: set[str] | None = None) -> list[Exclusion]:
    """The file's exclusions; none if it does not exist. `links`: the robot's link names, to
    refuse an entry naming a link the robot does not have (a typo would silently monitor it)."""
    if not path.is_file():
        return []
    try:
        srdf = read_srdf(path)
    except UrdfError as err:
        raise ExclusionFileError(f"{path}: not valid XML: {err.parser}") from None
    out = []
    for n, el in enumerate(srdf.disabled_collisions):
        where = f"{path}: disable_collisions[{n}]"
        a, b, reason = el.link1, el.link2, el.reason
        if not a or not b:
            raise ExclusionFileError(f"{where}: needs both link1 and link2")
        if a == b:
            raise ExclusionFileError(f"{where}: link1 and link2 are the same link {a!r}")
        if reason not in REASONS:
            raise ExclusionFileError(f"{where}: reason must be one of {list(REASONS)}, got {reason!r}")
        if links is not None:
            unknown = [x for x in (a, b) if x not in links]
            if unknown:
                raise ExclusionFileError(f"{where}: no link {unknown[0]!r} in the robot "
                                         f"(links: {sorted(links)})")
        out.append(Exclusion(a, b, reason))
    return out
