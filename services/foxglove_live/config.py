"""Where the live Foxglove server listens: FLYALONG_FOXGLOVE_HOST (127.0.0.1) and
FLYALONG_FOXGLOVE_PORT (8765, Foxglove's default)."""

from __future__ import annotations

import os
from dataclasses import dataclass

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765


class FoxgloveConfigError(ValueError):
    pass


@dataclass(frozen=True)
class FoxgloveConfig:
    host: str = DEFAULT_HOST
    port: int = DEFAULT_PORT

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"


def load_foxglove_config(env: dict[str, str] | None = None) -> FoxgloveConfig:
    env = dict(os.environ) if env is None else env
    raw = env.get("FLYALONG_FOXGLOVE_PORT", str(DEFAULT_PORT))
    try:
        port = int(raw)
    except ValueError:
        raise FoxgloveConfigError(f"FLYALONG_FOXGLOVE_PORT: expected a port number, got {raw!r}") from None
    if not 0 < port <= 65535:
        raise FoxgloveConfigError(f"FLYALONG_FOXGLOVE_PORT: {port} is not a port number (1-65535)")
    return FoxgloveConfig(env.get("FLYALONG_FOXGLOVE_HOST", DEFAULT_HOST), port)
