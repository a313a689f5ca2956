"""Where a server of ours listens (the API, the viewer, the Foxglove bridge) and the URL a
person opens for it. Their `FLYALONG_<NAME>_HOST` and `FLYALONG_<NAME>_PORT` are read by one
rule, services.settings' (a port is 0-65535, 0 asking the system for a free one: the server
then reports the one it got; empty is unset).

A server on every interface (0.0.0.0, ::, or an empty host) is reached on this machine
through loopback; an IPv6 host is written in brackets.
"""

from __future__ import annotations

import ipaddress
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

