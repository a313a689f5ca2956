"""Waiting in tests for the thing itself, never for a fixed time.

Every wait here returns as soon as what it waits for has happened, and fails the test at its
deadline saying what did not happen. Deadlines are generous (machines are shared and slow);
they cost nothing when things go right.
"""

from __future__ import annotations

import subprocess
import threading
import time
from collections.abc import Callable, Iterable
from typing import IO, Any, Protocol, TypeVar

T = TypeVar("T")
POLL = 0.05  # s between two looks at something that cannot tell us (a file, a page)


class Queue(Protocol):
    def get(self, timeout: float | None = None) -> Any: ...  # None once `timeout` has passed


def until(check: Callable[[], T | None], timeout: float, what: str, poll: float = POLL) -> T:
    """`check()`'s first truthy result. An exception from `check` counts as "not yet" (a file
    half written, a page still loading) and is named in the failure if it is the last word."""
    deadline = time.monotonic() + timeout
    last: Exception | None = None
    while True:
        try:
            got = check()
            last = None
        except Exception as err:  # noqa: BLE001 - not there yet; reported at the deadline
            got, last = None, err
        if got:
            return got
        if time.monotonic() >= deadline:
            raise AssertionError(f"timed out after {timeout:g} s waiting for {what}"
                                 + (f" (last: {last!r})" if last is not None else ""))
        time.sleep(poll)


def next_item(inbox: Queue, match: Callable[[Any], bool], timeout: float, what: str,
              seen: list | None = None) -> Any:
    """The first item from `inbox` that `match`es; every item read on the way, that one
    included, is appended to `seen`."""
    deadline = time.monotonic() + timeout
    while (left := deadline - time.monotonic()) > 0:
        item = inbox.get(timeout=left)
        if item is None:
            continue
        if seen is not None:
            seen.append(item)
        if match(item):
            return item
    raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")


def drain(inbox: Queue, quiet: float = 1.0, limit: float = 120.0,
          stamped: bool = False) -> list:
    """Everything `inbox` delivers until it has been quiet for `quiet` seconds: a stream that
    has ended. With `stamped`, (wall time received, item) pairs. Fails if the stream is still
    going after `limit` seconds."""
    out: list = []
    deadline = time.monotonic() + limit
    while (item := inbox.get(timeout=quiet)) is not None:
        out.append((time.time(), item) if stamped else item)
        if time.monotonic() > deadline:
            raise AssertionError(f"the stream did not end within {limit:g} s ({len(out)} items)")
    return out


def linked(bus: Any, services: Iterable[str], timeout: float = 20.0) -> None:
    """Until every named service ("recorder", or one instance: "recorder/host-123") has
    answered a liveliness query from this session (a services.bus.Bus). The answer comes over
    the link between the two sessions, after all that this session declared before the query
    (its subscriptions): from then on what the service publishes reaches them. And the token,
    which a service declares after its subscriptions, came before: what this session publishes
    reaches the service."""
    wanted = set(services)

    def answered() -> bool:
        alive = bus.alive(timeout=2.0)
        return wanted <= {s for s, _ in alive} | {f"{s}/{i}" for s, i in alive}

    until(answered, timeout, f"{', '.join(sorted(wanted))} to answer on the bus")


class Lines:
    """A child process's output, read line by line on a thread of its own (the test never
    blocks on a pipe), with waits on what it prints. Given the process (`proc`), a wait also
    ends when it exits: its children may hold the pipe open long after."""

    EXIT_GRACE = 1.0  # s: what it printed just before it exited may still be in the pipe

    def __init__(self, stream: IO[str], proc: subprocess.Popen | None = None) -> None:
        self.proc = proc
        self.lines: list[str] = []
        self.times: list[float] = []  # when each line arrived (time.monotonic())
        self.ended = False
        self._changed = threading.Condition()
        self._thread = threading.Thread(target=self._pump, args=(stream,), daemon=True)
        self._thread.start()

    def _pump(self, stream: IO[str]) -> None:
        try:
            for line in stream:
                with self._changed:
                    self.times.append(time.monotonic())
                    self.lines.append(line)
                    self._changed.notify_all()
        finally:
            with self._changed:
                self.ended = True
                self._changed.notify_all()

    def text(self) -> str:
        with self._changed:
            return "".join(self.lines)

    def wait_for(self, match: str | Callable[[str], bool], timeout: float,
                 what: str | None = None) -> str:
        """The first line (printed before or within `timeout` s) that contains `match`, or for
        which `match(line)` is true. Fails at the deadline, or as soon as the output ends (or
        the process exits) without it."""
        test = (lambda line: match in line) if isinstance(match, str) else match
        what = what or repr(match)
        deadline = time.monotonic() + timeout
        seen = 0
        with self._changed:
            while True:
                for line in self.lines[seen:]:
                    if test(line):
                        return line
                seen = len(self.lines)
                now = time.monotonic()
                if self.proc is not None and self.proc.poll() is not None:
                    deadline = min(deadline, now + self.EXIT_GRACE)  # once, then it only shrinks
                if self.ended or now >= deadline:
                    if self.ended:
                        why = "the output ended"
                    elif self.proc is not None and self.proc.poll() is not None:
                        why = f"the process exited with code {self.proc.returncode}"
                    else:
                        why = f"timed out after {timeout:g} s"
                    raise AssertionError(f"{why} waiting for {what}; it printed:\n"
                                         + "".join(self.lines))
                self._changed.wait(min(deadline - now, 0.1))

    def join(self, timeout: float = 10.0) -> str:
        """All of the output, once it has ended (the process closed it)."""
        self._thread.join(timeout)
        if self._thread.is_alive():
            raise AssertionError(f"the output did not end within {timeout:g} s:\n{self.text()}")
        return self.text()
