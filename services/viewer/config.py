"""Where the viewer listens: FLYALONG_VIEWER_HOST (default 127.0.0.1, loopback only) and
FLYALONG_VIEWER_PORT (default 8080), by services.address's rule. Light on imports: `flyalong up`
reads it to print the URL."""

from __future__ import annotations

import os
from dataclasses import dataclass

from services.address import Address, AddressError, address_from_env

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8080


class ViewerConfigError(AddressError):
    pass


@dataclass(frozen=True)
class ViewerConfig:
    host: str = DEFAULT_HOST
    port: int = DEFAULT_PORT

    @property
    def url(self) -> str:
        return Address(self.host, self.port).url()


def load_viewer_config(env: dict[str, str] | None = None) -> ViewerConfig:
    try:
        a = address_from_env(os.environ if env is None else env, "VIEWER", DEFAULT_HOST, DEFAULT_PORT)
    except AddressError as err:
        raise ViewerConfigError(str(err)) from None
    return ViewerConfig(a.host, a.port)
