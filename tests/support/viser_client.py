"""A minimal viser wire client: connects to a viewer like a browser does and records, from
the zstd-compressed msgpack frames it is sent, each pose update of the robot's base node."""

from __future__ import annotations

import threading
import time

import msgspec
import viser
import viser._messages
import websockets.sync.client
import zstandard

BASE = "/chaser/base"


class WireClient:
    """Connects to a viser server like the browser does and decodes what it is sent."""

    def __init__(self, url: str) -> None:
        self.ws = websockets.sync.client.connect(
            url, subprotocols=[f"viser-v{viser.__version__}"], max_size=None, open_timeout=10)
        # A browser's first camera pose: viser counts a client as connected from then on (and
        # the viewer renders at its full rate only for connected clients).
        camera = viser._messages.ViewerCameraMessage(
            wxyz=(1.0, 0.0, 0.0, 0.0), position=(0.0, -4.0, 3.0), fov=1.0, near=0.01, far=100.0,
            image_height=480, image_width=640, look_at=(0.0, 0.0, 0.0), up_direction=(0.0, 0.0, 1.0))
        self.ws.send(msgspec.msgpack.encode(camera.as_serializable_dict()))
        self.zstd = zstandard.ZstdDecompressor()
        self.updates: list[tuple[float, float]] = []  # (wall time, base x) per base pose update
        self.messages = 0
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self) -> None:
        while not self.stop.is_set():
            try:
                frame = self.ws.recv(timeout=0.5)
            except TimeoutError:
                continue
            except websockets.exceptions.ConnectionClosed:
                return
            assert isinstance(frame, bytes)
            n = int.from_bytes(frame[8:16], "little")
            inner = msgspec.msgpack.decode(self.zstd.decompress(frame[16:16 + n],
                                                                 max_output_size=1 << 30))
            now = time.monotonic()
            for message in inner["messages"]:
                self.messages += 1
                if message.get("type") == "SetPositionMessage" and message.get("name") == BASE:
                    self.updates.append((now, float(message["position"][0])))

    def close(self) -> None:
        self.stop.set()
        self.ws.close()
        self.thread.join(timeout=5)
