"""Group commit: writes that callers queue from any thread, done by one writer thread, each
round all that queued meanwhile in one transaction (docs/decisions/0045).

A caller's future is answered only once the round's transaction has committed, so nothing is
acknowledged that is not stored: if the round fails (the database down, an error mid-round),
every future of that round gets the exception and none of the round's writes is kept. Items
are done in the order they were queued.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import Future
from typing import Generic, TypeVar

T = TypeVar("T")
R = TypeVar("R")

# An outcome per item: its result, or the exception that item alone raised (IdConflict...):
# the round commits what the others did.
Outcome = R | BaseException


class Closed(RuntimeError):
    """The writer was closed: nothing is written any more."""


class GroupCommit(Generic[T, R]):
    """`run(items)` does one round (one transaction, committed before it returns) and gives one
    outcome per item, or raises: then the whole round failed."""

    def __init__(self, run: Callable[[Sequence[T]], Sequence[Outcome]], max_round: int = 256,
                 name: str = "group-commit") -> None:
        self._run = run
        self.max_round = max_round
        self._queue: queue.SimpleQueue[tuple[T, Future] | None] = queue.SimpleQueue()
        self._closed = False
        self.rounds = 0  # rounds committed or failed (the bench and the tests read them)
        self.items = 0
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)
        self._thread.start()

    def submit(self, item: T) -> Future:
        """The item's future: its result once its round has committed, or the exception."""
        f: Future = Future()
        if self._closed:
            f.set_exception(Closed("the database writer is closed"))
            return f
        self._queue.put((item, f))
        return f

    def close(self, timeout: float = 5.0) -> None:
        """What is queued still gets its round; later submissions are refused."""
        self._closed = True
        self._queue.put(None)
        self._thread.join(timeout)

    def _loop(self) -> None:
        while True:
            first = self._queue.get()
            if first is None:
                return
            round_ = [first]
            stop = False
            while len(round_) < self.max_round:
                try:
                    nxt = self._queue.get_nowait()
                except queue.Empty:
                    break
                if nxt is None:
                    stop = True
                    break
                round_.append(nxt)
            self._do(round_)
            if stop:
                self._drain()
                return

    def _drain(self) -> None:
        while True:
            try:
                nxt = self._queue.get_nowait()
            except queue.Empty:
                return
            if nxt is not None:
                self._do([nxt])

    def _do(self, round_: list[tuple[T, Future]]) -> None:
        items = [item for item, _f in round_]
        try:
            outcomes = self._run(items)
            if len(outcomes) != len(items):
                raise RuntimeError(f"a round of {len(items)} gave {len(outcomes)} outcomes")
        except BaseException as err:  # noqa: BLE001 - the round failed: every caller hears it
            for _item, f in round_:
                f.set_exception(err)
        else:
            for (_item, f), out in zip(round_, outcomes, strict=True):
                if isinstance(out, BaseException):
                    f.set_exception(out)
                else:
                    f.set_result(out)
        finally:
            self.rounds += 1
            self.items += len(items)
