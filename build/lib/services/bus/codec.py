"""JSON codec of the message models: the same bytes on Zenoh, in MCAP and over REST."""

from __future__ import annotations

from typing import TypeVar

from pydantic import BaseModel, ValidationError

from services.messages._loading import format_validation_error

M = TypeVar("M", bound=BaseModel)
ENCODING = "application/json"


class DecodeError(ValueError):
    """A payload that is not a valid message; the text names the bad fields."""


def encode(message: BaseModel) -> bytes:
    return message.model_dump_json().encode()


def decode(model: type[M], payload: bytes) -> M:
    try:
        return model.model_validate_json(payload)
    except ValidationError as err:
        lines = format_validation_error(err)
        raise DecodeError(f"not a valid {model.__name__}: " + "; ".join(lines)) from None
