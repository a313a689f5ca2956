"""The viewer's cost per browser: one viewer app on a recording of the short paper mission, 1, 2
and 4 browsers connected (websocket clients that read what they are sent and drop it), rendered
at 30 frames a second for a few seconds while each frame shows a new state. Two cases: every
browser on the same state (what they share is computed once: the poses, the lines, the plots,
the lists) and each browser at a time of its own (everything is its own).

Prints a table and writes bench/results/viewer.json; the baseline is one browser, in the same
run. The cost is the process's CPU time a frame (the render thread and viser's event loop, which
compresses and sends each browser's messages). Figures only: nothing passes or fails.

    python bench/viewer.py [--seconds 4]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import viser  # noqa: E402
import websockets.sync.client  # noqa: E402

from services.messages import encode, load_mission  # noqa: E402
from services.simulate import run_mission  # noqa: E402
from services.viewer.app import ViewerApp  # noqa: E402
from services.viewer.model import ViewerModel  # noqa: E402
from tests.support.missions import short_paper  # noqa: E402
from tests.support.system import free_port  # noqa: E402
from tests.support.viser_client import WireClient  # noqa: E402

FPS = 30.0


class Sink(WireClient):
    """A browser that reads its messages and drops them (no decoding: the bench's own CPU)."""

    def _read(self) -> None:
        while not self.stop.is_set():
            try:
                self.ws.recv(timeout=0.5)
            except TimeoutError:
                continue
            except websockets.exceptions.ConnectionClosed:
                return


def case(app: ViewerApp, times: list[float], browsers: int, own: bool, seconds: float) -> float:
    """CPU seconds of the process per frame."""
    sinks = [Sink(f"ws://127.0.0.1:{app.port}") for _ in range(browsers)]
    deadline = time.monotonic() + 15
    while len(app.browsers) < browsers and time.monotonic() < deadline:
        time.sleep(0.05)
    watches = [b.watch for b in app.watching()]
    for w in watches:
        app.model.control("pause", watch=w)
    time.sleep(1.0)  # the panels and scenes sent
    frames = int(seconds * FPS)
    cpu = time.process_time()
    start = time.monotonic()
    for k in range(frames):
        for i, w in enumerate(watches):
            t = times[(k * 7 + (i * 311 if own else 0)) % len(times)]
            app.model.control("seek", t, watch=w)
        app.render()
        delay = start + (k + 1) / FPS - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    time.sleep(0.3)  # what the event loop still sends
    used = time.process_time() - cpu
    for s in sinks:
        s.close()
    while app.browsers:
        time.sleep(0.05)
    return used / frames


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=4.0, help="rendered a case")
    args = ap.parse_args()
    spec = short_paper(load_mission(ROOT / "models" / "missions" / "paper-circle.yaml"))
    messages: list[tuple[str, object]] = []
    run_mission(spec, observers=[lambda topic, m: messages.append((topic, m))])
    model = ViewerModel()
    for topic, m in messages:
        model.ingest(spec.id, topic, encode(m))
    times = [m.t for topic, m in messages if topic == "state"]
    app = ViewerApp(model, port=free_port())
    results = []
    try:
        threading.Event().wait(0.5)
        for own in (False, True):
            for n in (1, 2, 4):
                ms = case(app, times, n, own, args.seconds) * 1e3
                results.append({"browsers": n, "own_time": own, "cpu_ms_per_frame": ms})
    finally:
        app.close()
    print(f"{'browsers':>8} {'each at':>14} {'CPU ms/frame':>13} {'vs one':>7}")
    for r in results:
        one = next(x for x in results if x["own_time"] == r["own_time"] and x["browsers"] == 1)
        r["vs_one"] = r["cpu_ms_per_frame"] / one["cpu_ms_per_frame"]
        print(f"{r['browsers']:>8} {'its own time' if r['own_time'] else 'the same':>14} "
              f"{r['cpu_ms_per_frame']:>13.2f} {r['vs_one']:>6.2f}x")
    out = {"python": platform.python_version(), "machine": platform.machine(),
           "viser": viser.__version__, "fps": FPS, "seconds": args.seconds, "cases": results}
    path = ROOT / "bench" / "results" / "viewer.json"
    path.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
