"""A real Flyalong on loopback for end-to-end tests: `flyalong up` as a subprocess on a port
of its own, and helpers to talk to it. Nothing is mocked."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from services.bus import Bus, BusConfig
from services.registry import NAMES as SERVICES

ROOT = Path(__file__).resolve().parents[1]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def processes_with(marker: str) -> list[int]:
    """PIDs of live processes whose environment contains `marker` (our unique endpoint)."""
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            if marker.encode() in (entry / "environ").read_bytes():
                state = (entry / "stat").read_text().split()[2]
                if state != "Z":
                    out.append(int(entry.name))
        except OSError:
            continue
    return out


class System:
    """`flyalong up` on its own seed port and prefix."""

    def __init__(self, prefix: str = "flyalong", only: tuple[str, ...] = (), **env: str) -> None:
        self.only = only  # start only these services (default: all)
        self.port = free_port()
        self.endpoint = f"tcp/127.0.0.1:{self.port}"
        self.viewer_port = free_port()  # the viewer's web port, its own like the bus port
        self.api_port = free_port()
        self.data = tempfile.mkdtemp(prefix="flyalong-data-")  # the API's database
        self.env = {**os.environ, "FLYALONG_ZENOH_CONNECT": self.endpoint,
                    "FLYALONG_PREFIX": prefix, "PYTHONPATH": str(ROOT),
                    "FLYALONG_TEST_MARKER": self.endpoint,
                    "FLYALONG_VIEWER_PORT": str(self.viewer_port),
                    "FLYALONG_API_PORT": str(self.api_port), "FLYALONG_DATA": self.data,
                    # The recorder that `up` starts writes here, not into the checkout.
                    "FLYALONG_RECORDINGS": tempfile.mkdtemp(prefix="flyalong-rec-"), **env}
        self.recordings = Path(self.env["FLYALONG_RECORDINGS"])
        self.api_url = f"http://127.0.0.1:{self.api_port}"
        self.config = BusConfig(connect=(self.endpoint,), prefix=prefix)
        self.proc: subprocess.Popen | None = None
        self.output: list[str] = []
        self.times: list[float] = []  # when each line of output arrived (time.monotonic())

    def cli(self, *args: str) -> list[str]:
        return [sys.executable, "-m", "services.cli", *args]

    def start(self, timeout: float = 60.0) -> None:
        argv = self.cli("up", *(["--only", ",".join(self.only)] if self.only else []))
        self.proc = subprocess.Popen(argv, env=self.env, cwd=ROOT, text=True,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        up = threading.Event()

        def pump() -> None:  # a thread reads the output, so the test never blocks on it
            assert self.proc is not None and self.proc.stdout is not None
            for line in self.proc.stdout:
                self.times.append(time.monotonic())
                self.output.append(line)
                if line.startswith("Ctrl-C stops everything"):
                    up.set()
            up.set()

        self.reader = threading.Thread(target=pump, daemon=True)
        self.reader.start()
        if not up.wait(timeout) or self.proc.poll() is not None:
            raise RuntimeError("flyalong up did not come up:\n" + "".join(self.output))

    def read_output(self) -> str:
        return "".join(self.output)

    def pids(self) -> dict[str, int]:
        """{service: pid} from the table `flyalong up` printed, updated by later lines."""
        out = {}
        for line in self.read_output().splitlines():
            parts = line.split()
            if len(parts) >= 3 and parts[0] in SERVICES and parts[1].isdigit():
                out[parts[0]] = int(parts[1])
        return out

    def run(self, *args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
        return subprocess.run(self.cli(*args), env=self.env, cwd=ROOT, capture_output=True,
                              text=True, timeout=timeout)

    def bus(self) -> Bus:
        return Bus(self.config)

    def stop(self) -> None:
        if self.proc is None:
            return
        self.proc.send_signal(signal.SIGINT)
        try:
            self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.reader.join(timeout=5)
        for pid in processes_with(self.endpoint):  # nothing may be left behind
            os.kill(pid, signal.SIGKILL)
            raise AssertionError(f"process {pid} was left running after flyalong up stopped")
