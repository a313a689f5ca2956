"""Messages built from numbers a service has already checked, at the rate of a control loop:
without pydantic's validation (tests validate such messages against the schema)."""

from __future__ import annotations

from typing import Any, TypeVar

from pydantic import BaseModel

M = TypeVar("M", bound=BaseModel)
_set = object.__setattr__


def trusted(cls: type[M], values: dict[str, Any]) -> M:
    """`cls.model_construct(**values)` for values that name every field (no defaults to fill,
    no aliases to look up): what model_construct does, without its per-field loop. A class
    with aliases or a post-init hook is refused (that loop would matter)."""
    if cls not in _checked:
        if (cls.__pydantic_post_init__ or cls.__pydantic_root_model__
                or any(f.alias is not None or f.validation_alias is not None
                       for f in cls.__pydantic_fields__.values())):
            raise TypeError(f"{cls.__name__}: trusted() cannot build it (aliases or post-init)")
        _checked.add(cls)
    m = cls.__new__(cls)
    _set(m, "__dict__", values)
    _set(m, "__pydantic_fields_set__", set(values))
    _set(m, "__pydantic_extra__", None)
    _set(m, "__pydantic_private__", None)
    return m


_checked: set[type] = set()
