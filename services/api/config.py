"""The API's configuration, from its environment variables (read by services.settings;
docs/api.md lists them)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from services.address import Address
from services.planner.limits import Limits
from services.settings import DEFAULTS, Settings, SettingsError


class ApiConfigError(ValueError):
    pass


@dataclass(frozen=True)
class ApiConfig:
    host: str = DEFAULTS.API_HOST
    port: int = DEFAULTS.API_PORT
    data_dir: Path = DEFAULTS.DATA
    database_url: str = ""
    token: str | None = None
    max_body: int = DEFAULTS.API_MAX_BODY
    max_waiting: int = DEFAULTS.API_MAX_WAITING
    retry_after: int = DEFAULTS.API_RETRY_AFTER
    recordings: Path = DEFAULTS.RECORDINGS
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


def database_url(raw: str | None, data_dir: Path) -> str:
    """The SQLAlchemy URL: psycopg (v3) for a plain postgresql:// URL (SQLAlchemy would pick
    psycopg2, which is not installed)."""
    if not raw:
        return f"sqlite:///{(data_dir / 'flyalong.db').as_posix()}"
    for plain in ("postgresql://", "postgres://"):
        if raw.startswith(plain):
            return "postgresql+psycopg://" + raw[len(plain):]
    return raw


def load_api_config(env: Mapping[str, str] | None = None) -> ApiConfig:
    try:
        s = Settings.from_env(env)
    except SettingsError as err:
        raise ApiConfigError(str(err)) from None
    return ApiConfig(
        host=s.API_HOST,
        port=s.API_PORT,
        data_dir=s.DATA,
        database_url=database_url(s.DATABASE_URL, s.DATA),
        token=s.API_TOKEN.get_secret_value() if s.API_TOKEN is not None else None,
        max_body=s.API_MAX_BODY,
        max_waiting=s.API_MAX_WAITING,
        retry_after=s.API_RETRY_AFTER,
        recordings=s.RECORDINGS,
        limits=Limits.of(s),
    )
