"""A real Flyalong on loopback for end-to-end tests: `flyalong up` as a subprocess on a port
of its own, and helpers to talk to it. Nothing is mocked."""

from __future__ import annotations

import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import weakref
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from services.bus import Bus, BusConfig, Received
from services.messages import messages_of
from services.registry import NAMES as SERVICES
from tests.support.waits import Lines, until

ROOT = Path(__file__).resolve().parents[2]


def one_per_message(items: list) -> list[Received]:
    """The bus's items with each block of a stream (a `state` or `clearance` payload: one or
    more messages, a line each) taken apart into one item a message, as a recording holds
    them. Items that are not Received are dropped."""
    out: list[Received] = []
    for item in items:
        if not isinstance(item, Received):
            continue
        if "/missions/" in item.key:
            out += [Received(item.key, m) for m in messages_of(item.key.rsplit("/", 1)[-1], item.payload)]
        else:
            out.append(item)
    return out


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process so far (/proc/PID/stat), all its threads."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def small_disk_at(where: Path, size: str) -> Iterator[Path]:
    """`where`, a tmpfs of `size` (`mount`'s units: 256k, 1m) while the block runs: a disk that
    fills up. Skips the test where mounting is not allowed (not root, no CAP_SYS_ADMIN)."""
    where.mkdir(parents=True, exist_ok=True)
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a {size} tmpfs here: {r.stderr.strip()}")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], check=False)


def processes_with(marker: str) -> list[int]:
    """PIDs of live processes whose environment contains `marker` (a System's own)."""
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


def scratch(prefix: str, owner: object) -> str:
    """A temporary folder that goes when `owner` does (or at exit): hundreds of systems and
    API processes in a run, each with its recordings (the soak's ~0.6 GB), must not fill the
    disk of the machine that runs the suite."""
    path = tempfile.mkdtemp(prefix=prefix)
    weakref.finalize(owner, shutil.rmtree, path, ignore_errors=True)
    return path


class System:
    """`flyalong up` on its own seed port and prefix."""

    def __init__(self, prefix: str = "flyalong", only: tuple[str, ...] = (), **env: str) -> None:
        self.only = only  # start only these services (default: all)
        self.port = free_port()
        self.endpoint = f"tcp/127.0.0.1:{self.port}"
        self.viewer_port = free_port()  # the viewer's web port, its own like the bus port
        self.api_port = free_port()
        self.data = scratch("flyalong-data-", self)  # the API's database
        # In the environment of every process of this system (inherited): how to find them all.
        self.marker = f"flyalong-test-{secrets.token_hex(8)}"
        self.env = {**os.environ, "FLYALONG_ZENOH_CONNECT": self.endpoint,
                    "FLYALONG_PREFIX": prefix, "PYTHONPATH": str(ROOT),
                    "FLYALONG_TEST_MARKER": self.marker,
                    "FLYALONG_VIEWER_PORT": str(self.viewer_port),
                    "FLYALONG_API_PORT": str(self.api_port), "FLYALONG_DATA": self.data,
                    # The recorder that `up` starts writes here, not into the checkout.
                    "FLYALONG_RECORDINGS": scratch("flyalong-rec-", self), **env}
        self.recordings = Path(self.env["FLYALONG_RECORDINGS"])
        self.api_url = f"http://127.0.0.1:{self.api_port}"
        self.config = BusConfig(connect=(self.endpoint,), prefix=prefix)
        self.proc: subprocess.Popen | None = None
        self.out: Lines | None = None  # what `flyalong up` prints, as it comes

    @staticmethod
    def cli(*args: str) -> list[str]:
        """`flyalong <args>` as an argv (no system needed: System.cli(...))."""
        return [sys.executable, "-m", "services.cli", *args]

    def start(self, timeout: float = 60.0) -> None:
        """`flyalong up`, until it says it is up. If it does not (it fails, or times out),
        everything it started is stopped before the error is raised."""
        argv = self.cli("up", *(["--only", ",".join(self.only)] if self.only else []))
        self.proc = subprocess.Popen(argv, env=self.env, cwd=ROOT, text=True,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        self.out = Lines(self.proc.stdout, self.proc)  # type: ignore[arg-type]
        try:
            self.out.wait_for(lambda line: line.startswith("Ctrl-C stops everything"), timeout,
                              "flyalong up to be up")
        except AssertionError as err:
            left = self._stop()
            raise RuntimeError(f"flyalong up did not come up ({err.args[0].splitlines()[0]})"
                               + (f"; killed what it left running: {left}" if left else "")
                               + ":\n" + self.read_output()) from None

    def read_output(self) -> str:
        return self.out.text() if self.out is not None else ""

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

    def launch(self, *args: str, stop_signal: int = signal.SIGINT) -> Running:
        """`flyalong <args>` running beside the test on this system's bus (a `with` block
        stops it at its end)."""
        return Running(self.cli(*args), self.env, stop_signal)

    def stop(self) -> None:
        """Ctrl-C to `flyalong up`, as a user stops it; then nothing it started may be left:
        what still runs is killed, and that is an error."""
        left = self._stop()
        if left:
            raise AssertionError(f"processes {left} were left running after flyalong up stopped")

    def _stop(self) -> list[int]:
        """Stop `flyalong up` (SIGINT, SIGKILL after a grace period), then kill whatever still
        runs on this system's marker (its services run in sessions of their own: those of a
        killed `up` stop by themselves, but may still be stopping); returns the pids that had
        to be killed that way."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        left = kill_all_with(self.marker)
        if self.out is not None:  # it ends once the last process that held the pipe has
            self.out.join(timeout=5)
        return left


def kill_all_with(marker: str, timeout: float = 10.0) -> list[int]:
    """SIGKILL every process whose environment holds `marker`, and wait until they are gone."""
    left = processes_with(marker)
    for pid in left:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass  # it ended meanwhile
    until(lambda: not processes_with(marker), timeout, f"processes {left} to end")
    return left


def stop_process(proc: subprocess.Popen, sig: int = signal.SIGTERM, timeout: float = 15.0) -> None:
    """Stop a process a test started: `sig` (it says goodbye), SIGKILL if it has not ended
    within `timeout` seconds; reaped either way. Nothing if it had ended already."""
    if proc.poll() is not None:
        return
    proc.send_signal(sig)
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


class Running:
    """A command running beside a test: its process, and its output as it comes (`out`)."""

    def __init__(self, argv: list[str], env: dict[str, str],
                 stop_signal: int = signal.SIGINT) -> None:
        self.stop_signal = stop_signal
        self.proc = subprocess.Popen(argv, env=env, cwd=ROOT, text=True, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT)
        self.out = Lines(self.proc.stdout, self.proc)  # type: ignore[arg-type]

    def wait(self, timeout: float) -> str:
        """Its whole output, once it has ended by itself within `timeout` seconds."""
        self.proc.wait(timeout=timeout)
        return self.out.join()

    def stop(self, timeout: float = 10.0) -> str:
        """Its whole output, once stopped (`stop_signal`, SIGKILL if that does not do)."""
        stop_process(self.proc, self.stop_signal, timeout)
        return self.out.join()

    def __enter__(self) -> Running:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
