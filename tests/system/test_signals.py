"""services.signals in real processes: a stop signal that arrives while the main thread holds
the stop Event's own lock still stops it (a handler calling Event.set() hangs there), and a
process that does not end in time after its signal is ended, by us or else by the kernel."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import time

import pytest

from tests.support.system import ROOT

pytestmark = pytest.mark.system  # real processes and their signals

# The main thread holds the Event's lock (as inside Event.set() or Event.wait()) when two
# SIGTERMs arrive: the relay sets the Event once the lock is free.
HELD_LOCK = """
    import os, signal, threading, time
    {install}
    with stop._cond:
        os.kill(os.getpid(), signal.SIGTERM)
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.3)  # the handlers run in here, on this thread
    print("stopped" if stop.wait(5) else "not stopped", flush=True)
"""
OURS = "from services.signals import stop_on_signals\nstop = threading.Event()\nstop_on_signals(stop)"
NAIVE = "stop = threading.Event()\nsignal.signal(signal.SIGTERM, lambda *_: stop.set())"


def run(code: str, timeout: float = 20) -> tuple[subprocess.CompletedProcess, float]:
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=ROOT, capture_output=True,
                       text=True, timeout=timeout)
    return p, time.monotonic() - t0


def test_a_signal_while_the_main_thread_holds_the_events_lock_still_stops():
    p, _ = run(HELD_LOCK.format(install=OURS.replace("\n", "\n    ")))
    assert (p.returncode, p.stdout.strip()) == (0, "stopped"), p.stderr


def test_the_naive_handler_hangs_there():  # the control: what services.signals is for
    p = subprocess.Popen([sys.executable, "-c", textwrap.dedent(
        HELD_LOCK.format(install=NAIVE.replace("\n", "\n    ")))], cwd=ROOT, stdout=subprocess.PIPE)
    try:
        assert p.wait(timeout=3) is None, "the naive handler did not hang"
    except subprocess.TimeoutExpired:
        pass
    finally:
        p.kill()
        p.wait()


def test_a_process_that_does_not_stop_in_time_is_ended_and_says_so():
    p, took = run("""
        import os, signal, sys, threading, time
        from services.signals import stop_on_signals
        stop = threading.Event()
        stop_on_signals(stop, exit_after=1.0, on_overdue=lambda: print("overdue", file=sys.stderr))
        os.kill(os.getpid(), signal.SIGTERM)
        stop.wait(5)
        print("stop seen", flush=True)
        time.sleep(30)  # a shutdown that hangs
    """)
    assert (p.returncode, p.stdout.strip(), p.stderr.strip()) == (1, "stop seen", "overdue")
    assert 0.9 < took < 10


def test_the_kernel_ends_it_when_the_gil_is_never_given_back():
    # After the stop, the main thread runs C code that keeps the GIL (a builtin sum over a huge
    # range): our own exit cannot run, the kernel's SIGALRM ends the process.
    p, took = run("""
        import os, signal, threading
        from services.signals import stop_on_signals
        stop = threading.Event()
        stop_on_signals(stop, exit_after=1.0)
        os.kill(os.getpid(), signal.SIGTERM)
        stop.wait(5)
        sum(range(10**12))
    """)
    assert p.returncode == -signal.SIGALRM, (p.returncode, p.stderr)
    assert 1.0 < took < 10


def test_other_signals_are_not_a_stop():
    p, _ = run("""
        import os, signal, threading
        from services.signals import stop_on_signals
        stop = threading.Event()
        signal.signal(signal.SIGUSR1, lambda *_: None)  # a Python handler: its byte reaches the pipe
        stop_on_signals(stop, (signal.SIGTERM,))
        os.kill(os.getpid(), signal.SIGUSR1)
        first = stop.wait(0.5)
        os.kill(os.getpid(), signal.SIGTERM)
        print(first, stop.wait(5), flush=True)
    """)
    assert p.stdout.strip() == "False True", p.stderr
