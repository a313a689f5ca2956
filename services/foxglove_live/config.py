"""Where the live Foxglove server listens: FLYALONG_FOXGLOVE_HOST (127.0.0.1) and
FLYALONG_FOXGLOVE_PORT (8765, Foxglove's default), by services.settings' rule."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from services.address import Address, AddressError
from services.settings import DEFAULTS, Settings, SettingsError


class FoxgloveConfigError(AddressError):
    pass


@dataclass(frozen=True)
class FoxgloveConfig:
    host: str = DEFAULTS.FOXGLOVE_HOST
    port: int = DEFAULTS.FOXGLOVE_PORT

    @property
    def url(self) -> str:
        return Address(self.host, self.port).url("ws")


def load_foxglove_config(env: Mapping[str, str] | None = None) -> FoxgloveConfig:
    try:
        s = Settings.from_env(env)
    except SettingsError as err:
        raise FoxgloveConfigError(str(err)) from None
    return FoxgloveConfig(s.FOXGLOVE_HOST, s.FOXGLOVE_PORT)
