"""The bus: a Zenoh session from configuration, liveliness, and the service runner.

The wire format (key space, codec, topic -> message) is services.messages'.
"""

from .config import SEED_PORT, BusConfig, BusConfigError, load_config
from .session import (
    Bus,
    BusUnreachable,
    Inbox,
    Link,
    Liveliness,
    Publisher,
    Reach,
    Received,
    Withdrawal,
    instance_name,
)

__all__ = ["SEED_PORT", "Bus", "BusConfig", "BusConfigError", "BusUnreachable", "Inbox",
           "Link", "Liveliness", "Reach", "Publisher", "Received", "Withdrawal", "instance_name",
           "load_config"]
