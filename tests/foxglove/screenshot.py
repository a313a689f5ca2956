"""A screenshot of a recording in Foxglove Studio's own web build (studio.html), taken by
Debian's chromium in headless mode (WebGL in software).

    .venv/bin/python tests/foxglove/screenshot.py RECORDING.mcap OUT.png [--at SECONDS]

Serves this folder and the recording on a free loopback port (with HTTP range requests, which
Foxglove's remote-file source reads an indexed MCAP file with), opens the recording at the
mission's simulated time SECONDS (default 75: the paper mission's circle nearly closed), waits for the
app to draw, saves the page. Prints what the app logged at warning level or above."""

from __future__ import annotations

import argparse
import datetime
import http.server
import json
import os
import re
import socket
import threading
import time
from pathlib import Path

from mcap.reader import make_reader
from playwright.sync_api import sync_playwright

HERE = Path(__file__).resolve().parent
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]


def handler(recording: Path) -> type[http.server.SimpleHTTPRequestHandler]:
    class Files(http.server.SimpleHTTPRequestHandler):
        """This folder, and the recording at /recording.mcap, with byte ranges."""

        def __init__(self, *args, **kwargs) -> None:
            super().__init__(*args, directory=str(HERE), **kwargs)

        def translate_path(self, path: str) -> str:
            if path.split("?")[0] == "/recording.mcap":
                return str(recording)
            return super().translate_path(path)

        def send_head(self):
            path = self.translate_path(self.path)
            match = re.fullmatch(r"bytes=(\d+)-(\d*)", self.headers.get("Range", ""))
            if match is None or not os.path.isfile(path):
                return super().send_head()
            size = os.path.getsize(path)
            start, end = int(match[1]), int(match[2]) if match[2] else size - 1
            end = min(end, size - 1)
            f = open(path, "rb")  # noqa: SIM115 - closed by the server after copyfile
            f.seek(start)
            self.send_response(206)
            self.send_header("Content-Type", "application/octet-stream")
            self.send_header("Content-Range", f"bytes {start}-{end}/{size}")
            self.send_header("Content-Length", str(end - start + 1))
            self.end_headers()
            self.remaining = end - start + 1
            return f

        def copyfile(self, source, outputfile) -> None:
            left = getattr(self, "remaining", None)
            if left is None:
                return super().copyfile(source, outputfile)
            while left > 0 and (chunk := source.read(min(1 << 16, left))):
                outputfile.write(chunk)
                left -= len(chunk)

        def end_headers(self) -> None:
            self.send_header("Accept-Ranges", "bytes")
            super().end_headers()

        def log_message(self, *args) -> None:
            pass

    return Files


class Server(http.server.ThreadingHTTPServer):
    def handle_error(self, request, client_address) -> None:
        pass  # the app drops range requests it no longer needs: a broken pipe is no error


def mission_and_time(recording: Path, at: float) -> tuple[str, str]:
    """The mission id and the log time (ISO) of its first state at or after `at` s."""
    with open(recording, "rb") as f:
        reader = make_reader(f)
        mission = next(m.metadata["mission_id"] for m in reader.iter_metadata()
                       if m.name == "flyalong.mission")
        when = None
        for _, channel, message in reader.iter_messages():
            if channel.topic.endswith("/state"):
                when = message.log_time
                if json.loads(message.data)["t"] >= at:
                    break
    assert when is not None, "no state in the recording"
    stamp = datetime.datetime.fromtimestamp(when / 1e9, datetime.UTC)
    return mission, stamp.strftime("%Y-%m-%dT%H:%M:%S.%f")[:-3] + "Z"


def screenshot(recording: Path, out: Path, at: float = 75.0, wait: float = 90.0) -> list[str]:
    mission, when = mission_and_time(recording, at)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = Server(("127.0.0.1", port), handler(recording.resolve()))
    threading.Thread(target=server.serve_forever, daemon=True).start()
    base = f"http://127.0.0.1:{port}"
    url = (f"{base}/studio.html?ds=remote-file&ds.url={base}/recording.mcap"
           f"&mission={mission}&time={when}")
    logged: list[str] = []
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=FLAGS)
            page = browser.new_page(viewport={"width": 1400, "height": 860})
            page.on("console", lambda m: logged.append(f"{m.type}: {m.text}")
                    if m.type in ("warning", "error") and "GL Driver" not in m.text else None)
            page.on("pageerror", lambda e: logged.append(f"pageerror: {e}"))
            page.goto(url, wait_until="commit", timeout=120_000)
            page.get_by_text("/scene/models").first.wait_for(timeout=wait * 1000)
            time.sleep(min(wait, 45.0))  # the models load, the plots fill, the 3D panel draws
            page.screenshot(path=str(out))
            browser.close()
    finally:
        server.shutdown()
    return logged


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("recording", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--at", type=float, default=75.0, help="simulated time to show (s)")
    args = ap.parse_args()
    for line in screenshot(args.recording, args.out, args.at):
        print(line)


if __name__ == "__main__":
    main()
