"""How long a service waits before it looks again at a Zenoh channel that was empty.

Zenoh's channels (FifoChannel, RingChannel) have `try_recv` and a `recv` without a timeout, so
a service that must also notice its stop polls them. A short wait keeps a burst flowing; kept
up while nothing comes it is a process waking hundreds of times a second for nothing (an idle
`flyalong up` took ~3 % of a core in the recorder and in the viewer each). So: the short wait
while messages came recently, a longer one once the channel has been quiet for a while.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field


@dataclass
class IdlePace:
    busy_wait: float  # s between looks while messages came within the last `quiet_after`
    idle_wait: float  # s between looks once quiet for longer
    quiet_after: float = 0.5  # s without a message after which the channel counts as quiet
    clock: Callable[[], float] = time.monotonic
    _last: float = field(default=-1e18, init=False)

    def heard(self) -> None:
        """A message came."""
        self._last = self.clock()

    def wait(self) -> float:
        """How long to wait before the next look at the empty channel."""
        quiet = self.clock() - self._last >= self.quiet_after
        return self.idle_wait if quiet else self.busy_wait
