"""The API's settings, from environment variables (docs/api.md lists them).

| variable | default | what |
|---|---|---|
| FLYALONG_API_HOST | 127.0.0.1 | address to listen on (loopback: this machine only) |
| FLYALONG_API_PORT | 8000 | port |
| FLYALONG_DATA | var | folder of the SQLite database and the generated plots |
| FLYALONG_DATABASE_URL | sqlite:///$FLYALONG_DATA/flyalong.db | SQLAlchemy URL (postgresql://...) |
| FLYALONG_API_TOKEN | (none) | when set, every request needs `Authorization: Bearer <token>` |
| FLYALONG_API_MAX_BODY | 1048576 | bytes a request body may have |
| FLYALONG_API_MAX_WAITING | 32 | missions accepted but not yet running; beyond: 429 |
| FLYALONG_API_RETRY_AFTER | 5 | seconds a 429 asks the client to wait |
| FLYALONG_RECORDINGS | recordings | where the recorder writes (the API serves them from there) |
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from services.address import Address, AddressError, address_from_env
from services.planner.limits import Limits
from services.recorder.catalog import recordings_dir

DEFAULT_PORT = 8000


class ApiConfigError(ValueError):
    pass


@dataclass(frozen=True)
class ApiConfig:
    host: str = "127.0.0.1"
    port: int = DEFAULT_PORT
    data_dir: Path = Path("var")
    database_url: str = ""
    token: str | None = None
    max_body: int = 1 << 20
    max_waiting: int = 32
    retry_after: int = 5
    recordings: Path = Path("recordings")
    limits: Limits = Limits()  # the planner's, FLYALONG_MAX_STEPS / FLYALONG_MAX_STATES

    @property
    def url(self) -> str:
        return Address(self.host, self.port).url()

    @property
    def loopback(self) -> bool:
        return Address(self.host, self.port).loopback

    @property
    def plots_dir(self) -> Path:
        return self.data_dir / "plots"


def _int(env: dict[str, str], name: str, default: int, low: int = 1) -> int:
    raw = env.get(name)
    if raw is None or raw == "":
        return default
    try:
        value = int(raw)
    except ValueError:
        raise ApiConfigError(f"{name}: expected an integer, got {raw!r}") from None
    if value < low:
        raise ApiConfigError(f"{name}: must be at least {low}, got {value}")
    return value


def database_url(raw: str | None, data_dir: Path) -> str:
    """The SQLAlchemy URL: psycopg (v3) for a plain postgresql:// URL (SQLAlchemy would pick
    psycopg2, which is not installed)."""
    if not raw:
        return f"sqlite:///{(data_dir / 'flyalong.db').as_posix()}"
    for plain in ("postgresql://", "postgres://"):
        if raw.startswith(plain):
            return "postgresql+psycopg://" + raw[len(plain):]
    return raw


def load_api_config(env: dict[str, str] | None = None) -> ApiConfig:
    env = dict(os.environ) if env is None else env
    data_dir = Path(env.get("FLYALONG_DATA") or "var").expanduser()
    try:
        where = address_from_env(env, "API", "127.0.0.1", DEFAULT_PORT)
    except AddressError as err:
        raise ApiConfigError(str(err)) from None
    return ApiConfig(
        host=where.host,
        port=where.port,
        data_dir=data_dir,
        database_url=database_url(env.get("FLYALONG_DATABASE_URL"), data_dir),
        token=env.get("FLYALONG_API_TOKEN") or None,
        max_body=_int(env, "FLYALONG_API_MAX_BODY", 1 << 20),
        max_waiting=_int(env, "FLYALONG_API_MAX_WAITING", 32),
        retry_after=_int(env, "FLYALONG_API_RETRY_AFTER", 5),
        recordings=recordings_dir(env),
        limits=_limits(env),
    )


def _limits(env: dict[str, str]) -> Limits:
    try:
        return Limits.from_env(env)
    except ValueError as err:
        raise ApiConfigError(str(err)) from None
