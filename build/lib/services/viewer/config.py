"""Where the viewer listens: FLYALONG_VIEWER_HOST (default 127.0.0.1, loopback only) and
FLYALONG_VIEWER_PORT (default 8080). Light on imports: `flyalong up` reads it to print the URL."""

from __future__ import annotations

import os
from dataclasses import dataclass

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8080


class ViewerConfigError(ValueError):
    pass


@dataclass(frozen=True)
class ViewerConfig:
    host: str = DEFAULT_HOST
    port: int = DEFAULT_PORT

    @property
    def url(self) -> str:
        # A server on every interface is reached on this machine through loopback.
        host = "127.0.0.1" if self.host in ("0.0.0.0", "::", "") else self.host
        return f"http://{host}:{self.port}"


def load_viewer_config(env: dict[str, str] | None = None) -> ViewerConfig:
    env = dict(os.environ) if env is None else env
    raw = env.get("FLYALONG_VIEWER_PORT", str(DEFAULT_PORT))
    try:
        port = int(raw)
    except ValueError:
        raise ViewerConfigError(f"FLYALONG_VIEWER_PORT: expected a port number, got {raw!r}") from None
    if not 0 <= port <= 65535:
        raise ViewerConfigError(f"FLYALONG_VIEWER_PORT: {port} is not a port number (0-65535)")
    return ViewerConfig(env.get("FLYALONG_VIEWER_HOST", DEFAULT_HOST), port)
