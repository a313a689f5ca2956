"""The viewer under a 1 kHz state stream for half a minute: a real viewer process on a real bus,
watched from the outside as a browser would see it (its websocket), and its memory from /proc.

The browser's view: a minimal viser wire client (the frames are zstd-compressed msgpack
windows of messages) counting the pose updates of the robot's base node. The test streams
states whose base x encodes their time, so each update also says which state is on screen.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import pytest

from services.bus import Bus, BusConfig
from services.client import wait_for_services
from services.messages import MissionSpec, Pose, RobotState
from tests.support.system import free_port, stop_process
from tests.support.viser_client import WireClient
from tests.support.waits import until

pytestmark = [pytest.mark.system, pytest.mark.soak]  # half a minute of streaming

ROOT = Path(__file__).resolve().parents[2]
X_PER_SECOND = 0.001  # base x (m) per second of mission time: the state's time, readable on screen


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS")


@pytest.fixture()
def viewer():
    """A viewer service process on a bus of its own (this test holds the seed session)."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    port = free_port()
    prefix = "ratetest"
    env = {**os.environ, "FLYALONG_ZENOH_CONNECT": endpoint, "FLYALONG_PREFIX": prefix,
           "FLYALONG_VIEWER_PORT": str(port), "PYTHONPATH": str(ROOT)}
    with Bus(BusConfig(connect=(endpoint,), prefix=prefix).seed()) as bus:
        proc = subprocess.Popen([sys.executable, "-m", "services.cli", "service", "viewer"], env=env,
                                cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        try:
            wait_for_services(bus, ("viewer",), timeout=30)
            yield bus, proc, f"ws://127.0.0.1:{port}"
        finally:
            stop_process(proc)


def test_half_a_minute_at_1khz_keeps_the_render_rate_capped_and_memory_flat(viewer):
    bus, proc, url = viewer
    spec = MissionSpec.model_validate({
        "id": "kilohertz", "initial": {"joints": [0.0] * 6},
        "trajectory": [{"type": "hold", "duration": 30}],
        "control": {"rate_hz": 1000}, "state_rate_hz": 1000})
    bus.put(bus.keys.mission(spec.id, "spec"), spec)
    template = RobotState(mission_id=spec.id, seq=0, t=0.0, base={"position": [0, 0, 0]},
                          base_twist=[0.0] * 6, q=[0.0] * 6, dq=[0.0] * 6, ee={"position": [2, 0, 0]},
                          ee_ref={"position": [2, 0, 0]}, err_pos=0.0, err_rot=0.0, momentum=[0.0] * 6,
                          com=[0, 0, 0], sigma_min=0.3)
    client = WireClient(url)
    publish = bus.publisher(bus.keys.mission(spec.id, "state"))
    duration, rate = 30.0, 1000.0
    rss: list[tuple[float, float]] = []
    lags: list[tuple[float, float]] = []  # (mission time published, mission time on screen)
    start = time.monotonic()
    sent = 0
    next_sample = start + 1.0
    try:
        while True:
            now = time.monotonic()
            t = now - start
            if t >= duration:
                break
            while sent <= t * rate:  # paced to the wall clock: 1000 states per second
                ts = sent / rate
                publish(template.model_copy(update={
                    "seq": sent, "t": ts, "base": Pose(position=[ts * X_PER_SECOND, 0.0, 0.0]),
                    "q": [0.3 * ts % 6.0, 0.1, -0.2, 0.0, 0.5, 0.0]}))
                sent += 1
            if now >= next_sample:
                next_sample += 1.0
                rss.append((t, rss_mb(proc.pid)))
                if client.updates:
                    lags.append((t, client.updates[-1][1] / X_PER_SECOND))
            time.sleep(0.0005)  # pacing the stream, not waiting for anything
        last = (sent - 1) / rate
        until(lambda: client.updates and abs(client.updates[-1][1] / X_PER_SECOND - last) < 1e-6, 10,
              f"the last state (t={last:.3f} s) on screen")
    finally:
        publish.close()
        client.close()
    assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
    elapsed = duration
    assert sent / elapsed > 0.97 * rate, f"the test could not stream at {rate:g} Hz: {sent / elapsed:.0f}/s"

    # Render rate: base pose updates the browser got, per second of wall time.
    times = [w for w, _ in client.updates]
    first = times[0]
    per_second = [sum(1 for w in times if first + k <= w < first + k + 1)
                  for k in range(int(times[-1] - first))]
    steady = per_second[2:-2]
    print(f"\nrender: {statistics.median(steady):.0f}/s median, {max(steady)}/s max, "
          f"{len(times)} updates for {sent} states")
    assert max(steady) <= 36, per_second  # capped at ~30/s, whatever the 1000 states/s
    assert statistics.median(steady) >= 10, per_second  # and it keeps drawing (busy machines too)

    # No backlog: what is on screen trails what was sent by a fraction of a second.
    worst = max(t - shown for t, shown in lags[5:])
    final = client.updates[-1][1] / X_PER_SECOND
    print(f"lag: worst {worst * 1000:.0f} ms; last state on screen t={final:.3f} s "
          f"of {(sent - 1) / rate:.3f} s")
    assert worst < 1.0  # a backlog at 1 kHz would grow by the second
    assert final == pytest.approx((sent - 1) / rate, abs=1e-6)  # the very last state is drawn

    # Memory: flat once the history is full (from the start it thins, it does not grow).
    early = statistics.mean(mb for t, mb in rss if 10 <= t < 15)
    late = statistics.mean(mb for t, mb in rss if t >= duration - 5)
    print(f"viewer RSS: {rss[0][1]:.1f} MB at 1 s, {early:.1f} MB at 10-15 s, {late:.1f} MB in the last 5 s")
    assert late - early < 5.0, rss  # keeping every state would add ~10 MB here
