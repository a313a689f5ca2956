"""Running a service process: the bus, the liveliness token, signals, and a clean close."""

from __future__ import annotations

import ctypes
import functools
import os
import sys
import threading
from collections.abc import Callable

from services.settings import PREFIX, Settings
from services.signals import stop_on_signals

from .config import BusConfig
from .logs import log
from .service import Service
from .session import Bus

TRIM_INTERVAL = 5.0  # s between two returns of the freed heap to the system


def release_memory() -> None:
    """Give the heap's free pages back to the system (glibc's malloc_trim; elsewhere nothing).
    After a burst (twenty recordings open at once, the bus's buffers behind them) glibc keeps
    what was freed, so a process's resident size shows its high-water mark, not what it holds:
    trimmed, a leak shows as one, and the memory is the machine's again. A few ms at most."""
    trim = _malloc_trim()
    if trim is not None:
        trim(0)


@functools.cache
def _malloc_trim() -> Callable[[int], int] | None:
    """glibc's malloc_trim, looked up once (None where there is none)."""
    try:
        return ctypes.CDLL(None).malloc_trim
    except (AttributeError, OSError):
        return None


def _trim_memory(stop: threading.Event) -> None:
    while not stop.wait(TRIM_INTERVAL):
        release_memory()


# s from SIGTERM to the process's end at the latest: a shutdown that hangs (a Zenoh session
# closing while its peers vanish with it, as when `flyalong up` is killed) must not outlive
# the grace `flyalong up` gives (services.supervisor.GRACE) or leave a process behind.
EXIT_DEADLINE = 4.0




# s a thread may hold the GIL while another waits for it (Python's default: 5 ms). A Zenoh
# callback handing over a message waits that long behind a busy worker thread: on the gate's
# round trip, twice per block.
SWITCH_INTERVAL = 0.0005


def _niceness(service: str, default: int) -> int:
    """FLYALONG_NICE_<SERVICE> if set (a whole number), else the service's own."""
    field = "NICE_" + service.upper()
    text = getattr(Settings.from_env(), field, None)  # a service the settings do not name: its own
    if text is None:
        return default
    try:
        return int(text)
    except ValueError:
        log(service, f"{PREFIX}{field}: expected a whole number, got {text!r}; using {default}")
        return default


def run_service(factory: Callable[[Bus, threading.Event], Service],
                config: BusConfig | None = None, on_open: Callable[[Bus], object] | None = None) -> int:
    """Open the bus, start the service, declare its token once it listens, run until
    SIGTERM/SIGINT, then close everything. Meanwhile the freed heap goes back to the system
    every TRIM_INTERVAL seconds."""
    stop = threading.Event()
    name = getattr(factory, "name", "service")
    sys.setswitchinterval(SWITCH_INTERVAL)
    stop_on_signals(stop, exit_after=EXIT_DEADLINE, on_overdue=lambda: log(
        name, f"did not stop within {EXIT_DEADLINE:g} s of the signal: exiting now"))
    threading.Thread(target=_trim_memory, args=(stop,), name="trim", daemon=True).start()
    niceness = _niceness(name, getattr(factory, "niceness", 0))
    if niceness > 0:
        os.nice(niceness)
    with Bus(config) as bus:
        if on_open is not None:  # what the process sets up on the bus before the service runs
            on_open(bus)
        service = factory(bus, stop)
        bus.token(service.name, service.instance)
        service.log(f"running as {service.me} (bus: {bus.config.mode}, prefix {bus.keys.prefix})")
        try:
            service.run()
        finally:
            stop.set()
            service.log("stopped")
    return 0
