"""The robot catalogue on the bus: a process serves the models it holds and fetches those it
lacks (docs/keyspace.md, Models).

Every service process puts a catalogue of registered names (no paths: its names come from the
network) in place before it runs. A plan names its models by (name, digest); a host that does
not hold that digest asks `models/<name>/<digest>`, and whoever holds it (the API for the
uploads it registered, any process that fetched it before) answers with the packed files,
whose digest is checked before they are cached (services.robot's catalogue).
"""

from __future__ import annotations

import logging

from services.bus import Bus
from services.robot import Catalog, use_catalog

FETCH_TIMEOUT = 10.0  # s a host waits for the holder of a model it lacks

log = logging.getLogger("flyalong.models")


def attach_catalog(bus: Bus) -> Catalog:
    """This process's catalogue: registered names only, what it lacks fetched over `bus`, what
    it holds served on it."""

    def fetch(name: str, digest: str) -> bytes | None:
        log.info("fetching %s @ %s from the bus", name, digest[:12])
        return bus.fetch(bus.keys.model(name, digest), FETCH_TIMEOUT)

    catalog = Catalog(fetch=fetch, paths=False)

    def answer(key: str) -> bytes | None:
        parsed = bus.keys.parse_model(key)
        return None if parsed is None else catalog.held(*parsed)

    bus.serve(bus.keys.all_models(), answer)
    use_catalog(catalog)
    return catalog
