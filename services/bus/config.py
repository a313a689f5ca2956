"""Bus configuration: from defaults, a config file and environment variables (in that order).

The variables (read by services.settings; docs/keyspace.md lists them): FLYALONG_ZENOH_MODE,
FLYALONG_ZENOH_LISTEN, FLYALONG_ZENOH_CONNECT, FLYALONG_PREFIX, FLYALONG_CONFIG (the file: mode,
listen, connect, prefix, zenoh), FLYALONG_ZENOH_USER and FLYALONG_ZENOH_PASSWORD.

The `zenoh` section takes raw Zenoh keys: TLS, passwords, access control (deploy/bus/).

On one machine the defaults make every process a peer on loopback that listens on a port of
its own and connects to the seed port 7447, where `flyalong up` listens; Zenoh's gossip then
links the peers directly to each other. Multicast scouting is off.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

from services.messages import DocumentError, load_document
from services.settings import Settings, SettingsError, ZenohMode

SEED_PORT = 7447


class BusConfigError(ValueError):
    pass


HELD_BACK_KEY = "transport/link/tx/queue/congestion_control/block/wait_before_close"
HELD_BACK_US = 120_000_000  # µs a blocked publication may wait before its link is closed


@dataclass(frozen=True)
class BusConfig:
    mode: ZenohMode = "peer"
    listen: tuple[str, ...] = ("tcp/127.0.0.1:0",)
    connect: tuple[str, ...] = (f"tcp/127.0.0.1:{SEED_PORT}",)
    prefix: str = "flyalong"
    extra: dict = field(default_factory=dict)  # raw Zenoh config keys, for experts

    def seed(self) -> BusConfig:
        """The configuration of the process the others connect to first (`flyalong up`): it
        listens where they connect."""
        return replace(self, listen=self.connect, connect=())

    def zenoh(self):
        import zenoh

        c = zenoh.Config()
        c.insert_json5("mode", json.dumps(self.mode))
        c.insert_json5("scouting/multicast/enabled", "false")
        c.insert_json5("listen/endpoints", json.dumps(list(self.listen)))
        c.insert_json5("connect/endpoints", json.dumps(list(self.connect)))
        # A publisher held back by a slow subscriber (every stream is BLOCK: nothing dropped)
        # waits; Zenoh's default closes the link after 5 s of it, and a burst that kept the
        # recorder's queue full that long cut the kinematics off the bus: its token gone,
        # its missions failed `service-lost`, the plans sent meanwhile missed.
        c.insert_json5(HELD_BACK_KEY, json.dumps(HELD_BACK_US))
        for key, value in self.extra.items():
            c.insert_json5(key, json.dumps(value))
        return c


def _split(v: str) -> tuple[str, ...]:
    return tuple(x.strip() for x in v.split(",") if x.strip())


def load_config(env: Mapping[str, str] | None = None) -> BusConfig:
    try:
        s = Settings.from_env(env)
    except SettingsError as err:
        raise BusConfigError(str(err)) from None
    data: dict = {}
    path = s.CONFIG
    if path is not None:
        try:
            data = load_document(path.read_text(encoding="utf-8"), "yaml") or {}
        except (OSError, UnicodeDecodeError, DocumentError) as err:
            raise BusConfigError(f"FLYALONG_CONFIG={path}: cannot read: {err}") from None
        if not isinstance(data, dict):
            raise BusConfigError(f"FLYALONG_CONFIG={path}: expected a mapping")
        unknown = set(data) - {"mode", "listen", "connect", "prefix", "zenoh"}
        if unknown:
            raise BusConfigError(f"FLYALONG_CONFIG={path}: unknown keys {sorted(unknown)}")
    mode = s.ZENOH_MODE if s.ZENOH_MODE is not None else data.get("mode", "peer")
    if mode not in ("peer", "client", "router"):  # the file's (the variable's has its type)
        raise BusConfigError(f"FLYALONG_ZENOH_MODE: expected peer, client or router, got {mode!r}")
    default_listen = () if mode == "client" else ("tcp/127.0.0.1:0",)
    listen = data.get("listen", default_listen)
    connect = data.get("connect", (f"tcp/127.0.0.1:{SEED_PORT}",))
    if s.ZENOH_LISTEN is not None:
        listen = _split(s.ZENOH_LISTEN)
    if s.ZENOH_CONNECT is not None:
        connect = _split(s.ZENOH_CONNECT)
    prefix = s.PREFIX if s.PREFIX is not None else data.get("prefix", "flyalong")
    if not prefix or any(c in prefix for c in "*$#?") or prefix.startswith("/") or prefix.endswith("/"):
        raise BusConfigError(f"FLYALONG_PREFIX: not a usable key prefix: {prefix!r}")
    extra = dict(data.get("zenoh", {}))
    user = s.ZENOH_USER
    password = s.ZENOH_PASSWORD.get_secret_value() if s.ZENOH_PASSWORD is not None else None
    if bool(user) != bool(password):
        raise BusConfigError("FLYALONG_ZENOH_USER and FLYALONG_ZENOH_PASSWORD go together")
    if user:  # kept out of the config file: a secret belongs to the process, not the folder
        extra.update({"transport/auth/usrpwd/user": user, "transport/auth/usrpwd/password": password})
    return BusConfig(mode=mode, listen=tuple(listen), connect=tuple(connect), prefix=prefix,
                     extra=extra)
