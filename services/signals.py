"""Stop signals (SIGTERM, Ctrl-C) turned into a `threading.Event`, safely.

A Python signal handler runs on the main thread between two bytecodes, wherever that thread
is, so one that calls `Event.set()` can arrive while the main thread holds that Event's own
lock (inside `set()` or `wait()`) and then waits for it forever. That happened: a service
given SIGTERM twice while stopping hung in `Event.set()` until it was killed. Here the
handler does nothing at all; Python's C-level handler writes the signal's number to a pipe
(`signal.set_wakeup_fd`), which it does even while the main thread is stuck in C, and a
thread of ours reads it and sets the Event.

With `exit_after`, a process that has not ended that many seconds after the first signal
ends anyway: the thread logs it and calls `os._exit(1)`, and should it get no chance to run
then (the GIL held by a call that hangs while stopping), the kernel ends the process half a
second later (SIGALRM, armed before the stop is set, whose default action terminates).
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Callable, Iterable

ALARM_MARGIN = 0.5  # s between our own exit and the kernel's


def stop_on_signals(stop: threading.Event,
                    signals: Iterable[signal.Signals] = (signal.SIGTERM, signal.SIGINT),
                    exit_after: float | None = None,
                    on_overdue: Callable[[], None] = lambda: None) -> None:
    """Set `stop` at the first of `signals`; call from the main thread, once per process."""
    wanted = {int(s) for s in signals}
    read_end, write_end = os.pipe()
    os.set_blocking(write_end, False)  # set_wakeup_fd's requirement: a full pipe drops bytes
    for s in wanted:
        signal.signal(s, lambda *_: None)
    signal.set_wakeup_fd(write_end, warn_on_full_buffer=False)

    def relay() -> None:
        while not (set(os.read(read_end, 64)) & wanted):
            pass  # another signal with a Python handler (none of ours): not a stop
        if exit_after is not None:  # armed first: whatever the stopping then does to the GIL
            signal.setitimer(signal.ITIMER_REAL, exit_after + ALARM_MARGIN)
        stop.set()
        if exit_after is None:
            return
        threading.Event().wait(exit_after)
        on_overdue()
        os._exit(1)

    if exit_after is not None:  # SIGALRM's default, set here on the main thread where we can
        signal.signal(signal.SIGALRM, signal.SIG_DFL)
    threading.Thread(target=relay, name="signals", daemon=True).start()
