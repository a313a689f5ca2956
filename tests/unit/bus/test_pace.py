"""services.bus.pace: short waits while messages come, longer ones once the channel is quiet."""

from __future__ import annotations

from services.bus.pace import IdlePace


def test_short_waits_while_busy_long_ones_once_quiet():
    now = [100.0]
    pace = IdlePace(busy_wait=0.002, idle_wait=0.02, quiet_after=0.5, clock=lambda: now[0])
    assert pace.wait() == 0.02  # nothing ever came: quiet
    pace.heard()
    assert pace.wait() == 0.002
    now[0] += 0.49
    assert pace.wait() == 0.002  # still within the burst's tail
    now[0] += 0.01
    assert pace.wait() == 0.02
    pace.heard()  # a new message: short waits again at once
    assert pace.wait() == 0.002
