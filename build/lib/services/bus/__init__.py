"""The bus: Zenoh session from configuration, the key space, the JSON codec, liveliness."""

from .codec import DecodeError, decode, encode
from .config import SEED_PORT, BusConfig, BusConfigError, load_config
from .keys import Keys
from .session import Bus, BusUnreachable, Inbox, Liveliness, Received, instance_name

__all__ = ["SEED_PORT", "Bus", "BusConfig", "BusConfigError", "BusUnreachable", "DecodeError",
           "Inbox", "Keys", "Liveliness", "Received", "decode", "encode", "instance_name",
           "load_config"]
