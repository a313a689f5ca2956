"""The API as its own process for the tests: `flyalong service api` on free ports (HTTP and a
Zenoh peer endpoint of its own), a database of the test's choosing, and an httpx client."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx

from services.bus import Bus, BusConfig
from tests.support.system import ROOT, free_port, scratch, stop_process


class ApiProcess:
    def __init__(self, database_url: str, token: str | None = None, root: Path = ROOT,
                 **env: str) -> None:
        """`root`: the source tree to run (another checkout: bench/api.py's baseline)."""
        self.root = root
        self.port = free_port()
        self.bus_port = free_port()
        self.prefix = f"api-test-{self.port}"
        self.data = Path(scratch("flyalong-api-", self))
        self.recordings = self.data / "recordings"
        self.token = token
        self.env = {**os.environ, "PYTHONPATH": str(root), "FLYALONG_PREFIX": self.prefix,
                    "FLYALONG_ZENOH_LISTEN": f"tcp/127.0.0.1:{self.bus_port}",
                    "FLYALONG_ZENOH_CONNECT": "", "FLYALONG_API_PORT": str(self.port),
                    "FLYALONG_DATA": str(self.data), "FLYALONG_DATABASE_URL": database_url,
                    "FLYALONG_RECORDINGS": str(self.recordings), **env}
        if token:
            self.env["FLYALONG_API_TOKEN"] = token
        self.url = f"http://127.0.0.1:{self.port}"
        self.proc: subprocess.Popen | None = None
        self.output: list[str] = []

    def start(self, timeout: float = 60.0) -> ApiProcess:
        self.proc = subprocess.Popen([sys.executable, "-m", "services.cli", "service", "api"],
                                     env=self.env, cwd=self.root, text=True, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT)
        proc = self.proc

        def pump() -> None:
            assert proc.stdout is not None
            for line in proc.stdout:
                self.output.append(line)

        threading.Thread(target=pump, daemon=True).start()
        deadline = time.monotonic() + timeout
        while True:
            if proc.poll() is not None:
                raise RuntimeError("the API exited:\n" + "".join(self.output))
            try:
                if httpx.get(f"{self.url}/health", timeout=2).status_code == 200 and \
                        any("running as api/" in line for line in self.output):
                    return self
            except httpx.HTTPError:
                pass
            if time.monotonic() > deadline:
                self.stop()
                raise RuntimeError("the API did not answer:\n" + "".join(self.output))
            time.sleep(0.1)

    def client(self, token: str | None = "default") -> httpx.Client:
        headers = {}
        use = self.token if token == "default" else token
        if use:
            headers["Authorization"] = f"Bearer {use}"
        return httpx.Client(base_url=self.url, headers=headers, timeout=30)

    def bus(self) -> Bus:
        return Bus(BusConfig(listen=("tcp/127.0.0.1:0",), connect=(f"tcp/127.0.0.1:{self.bus_port}",),
                             prefix=self.prefix))

    def kill(self) -> None:
        """kill -9: no goodbye."""
        assert self.proc is not None
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(timeout=10)

    def stop(self) -> None:
        if self.proc is not None:
            stop_process(self.proc)
