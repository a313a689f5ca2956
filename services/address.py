"""Where a server of ours listens (the API, the viewer, the Foxglove bridge): one rule for
`FLYALONG_<NAME>_HOST` and `FLYALONG_<NAME>_PORT`, and the URL a person opens for it.

A port is 0-65535, 0 asking the system for a free one (the server then reports the one it
got). A server on every interface (0.0.0.0, ::, or an empty host) is reached on this machine
through loopback; an IPv6 host is written in brackets.
"""

from __future__ import annotations

import ipaddress
from collections.abc import Mapping
from dataclasses import dataclass

ANY = ("0.0.0.0", "::", "")


class AddressError(ValueError):
    """A host or port variable that is no address; the message names the variable."""


@dataclass(frozen=True)
class Address:
    host: str
    port: int

    def url(self, scheme: str = "http") -> str:
        host = ("::1" if self.host == "::" else "127.0.0.1") if self.host in ANY else self.host
        if ":" in host:
            host = f"[{host}]"
        return f"{scheme}://{host}:{self.port}"

    @property
    def loopback(self) -> bool:
        if self.host == "localhost":
            return True
        try:
            return ipaddress.ip_address(self.host).is_loopback
        except ValueError:
            return False


def address_from_env(env: Mapping[str, str], name: str, default_host: str,
                     default_port: int) -> Address:
    """`FLYALONG_<NAME>_HOST` (empty or unset: `default_host`) and `FLYALONG_<NAME>_PORT`."""
    variable = f"FLYALONG_{name}_PORT"
    raw = env.get(variable) or str(default_port)
    try:
        port = int(raw)
    except ValueError:
        raise AddressError(f"{variable}: expected a port number, got {raw!r}") from None
    if not 0 <= port <= 65535:
        raise AddressError(f"{variable}: {port} is not a port number (0-65535; 0: any free one)")
    return Address(env.get(f"FLYALONG_{name}_HOST") or default_host, port)
