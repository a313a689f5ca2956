"""The viewer tests' builders: a mission's messages as the bus carries them, an MCAP recording
of them in the recorder's layout, a clock the test moves by hand, a ViewerModel fed, and a
browser on a viewer app (a wire client connected: the app builds its panels and scene)."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from mcap.writer import Writer

from services.messages import Keys, MissionSpec, encode
from services.simulate import run_mission
from services.viewer import model as vm


def mission_messages(spec: MissionSpec) -> list[tuple[str, object]]:
    """Every (topic, message) of a mission, in the order the bus carries them."""
    out: list[tuple[str, object]] = []
    run_mission(spec, observers=[lambda topic, message: out.append((topic, message))])
    return out


def write_mcap(path: Path, spec_id: str, messages, prefix: str = "flyalong",
               foreign: bool = True, chunk_size: int = 64 * 1024) -> Path:
    """A recording in the recorder's layout (channel = full key, json, schema = class name),
    plus a Foxglove-style channel the viewer must skip."""
    keys = Keys(prefix)
    with path.open("wb") as f:
        w = Writer(f, chunk_size=chunk_size)
        w.start()
        schemas: dict[str, int] = {}
        channels: dict[str, int] = {}
        if foreign:
            fs = w.register_schema("foxglove.FrameTransforms", "jsonschema", b"{}")
            fc = w.register_channel("/tf", "json", fs)
        for i, (topic, message) in enumerate(messages):
            name = type(message).__name__
            if name not in schemas:
                schemas[name] = w.register_schema(name, "jsonschema", b"{}")
            key = keys.mission(spec_id, topic)
            if key not in channels:
                channels[key] = w.register_channel(key, "json", schemas[name])
            stamp = 1_000_000_000 + i * 1000
            w.add_message(channels[key], stamp, encode(message), stamp)
            if foreign and topic == "state" and i % 50 == 0:
                w.add_message(fc, stamp, b'{"transforms": []}', stamp)
        w.finish()
    return path


class ManualClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def feed(model: vm.ViewerModel, messages, mission_id: str = "paper-short") -> None:
    for topic, message in messages:
        model.ingest(mission_id, topic, encode(message))


@contextmanager
def browser_on(app) -> Iterator:
    """The `Browser` (services.viewer.browser) a viewer app builds for a client that connects,
    while that client stays connected."""
    from tests.support.viser_client import WireClient
    from tests.support.waits import until

    before = set(app.browsers)
    client = WireClient(f"ws://127.0.0.1:{app.port}")
    try:
        new = until(lambda: set(app.browsers) - before, 15, "the browser's panels and scene")
        yield app.browsers[next(iter(new))]
    finally:
        client.close()
