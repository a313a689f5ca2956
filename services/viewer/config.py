"""Where the viewer listens: FLYALONG_VIEWER_HOST (default 127.0.0.1, loopback only) and
FLYALONG_VIEWER_PORT (default 8080), by services.settings' rule. Light on imports: `flyalong up`
reads it to print the URL."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from services.address import Address, AddressError
from services.settings import DEFAULTS, Settings, SettingsError


class ViewerConfigError(AddressError):
    pass


@dataclass(frozen=True)
class ViewerConfig:
    host: str = DEFAULTS.VIEWER_HOST
    port: int = DEFAULTS.VIEWER_PORT

    @property
    def url(self) -> str:
        return Address(self.host, self.port).url()


def load_viewer_config(env: Mapping[str, str] | None = None) -> ViewerConfig:
    try:
        s = Settings.from_env(env)
    except SettingsError as err:
        raise ViewerConfigError(str(err)) from None
    return ViewerConfig(s.VIEWER_HOST, s.VIEWER_PORT)
