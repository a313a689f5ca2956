"""Where the live Foxglove server listens: FLYALONG_FOXGLOVE_HOST (127.0.0.1) and
FLYALONG_FOXGLOVE_PORT (8765, Foxglove's default), by services.address's rule."""

from __future__ import annotations

import os
from dataclasses import dataclass

from services.address import Address, AddressError, address_from_env

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765


class FoxgloveConfigError(AddressError):
    pass


@dataclass(frozen=True)
class FoxgloveConfig:
    host: str = DEFAULT_HOST
    port: int = DEFAULT_PORT

    @property
    def url(self) -> str:
        return Address(self.host, self.port).url("ws")


def load_foxglove_config(env: dict[str, str] | None = None) -> FoxgloveConfig:
    try:
        a = address_from_env(os.environ if env is None else env, "FOXGLOVE", DEFAULT_HOST,
                             DEFAULT_PORT)
    except AddressError as err:
        raise FoxgloveConfigError(str(err)) from None
    return FoxgloveConfig(a.host, a.port)
