"""`flyalong recover`, `flyalong replay`, `flyalong recordings` (registered by services/cli.py)."""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import threading
import time
from pathlib import Path

from services.signals import stop_on_signals


def _error(text: str) -> int:
    print(f"flyalong: error: {text}", file=sys.stderr)
    return 2


def _recover(args: argparse.Namespace) -> int:
    from .reading import NotARecording, verify
    from .recover import recover

    src = Path(args.file)
    if not src.is_file():
        return _error(f"recover: {src}: no such file")
    if args.output is None:
        try:
            count = verify(src)
        except Exception:  # noqa: BLE001 - not whole, whichever check failed: recovered below
            pass
        else:
            print(f"{src} is a valid recording ({count} messages): nothing to recover")
            return 0
    out = Path(args.output) if args.output else src.with_name(src.name + ".recovering")
    try:
        result = recover(src, out)
    except (NotARecording, OSError, ValueError) as err:  # not MCAP, unreadable, same path
        return _error(f"recover: {err}")
    if args.output is None:  # in place: the damaged original is kept beside it, nothing lost
        damaged = src.with_name(src.name + ".damaged")
        os.replace(src, damaged)
        os.replace(out, src)
        result.output = src
        print(result.describe())
        print(f"the original is kept as {damaged}")
    else:
        print(result.describe())
    return 0


def _replay(args: argparse.Namespace) -> int:
    import zenoh

    from services.bus import Bus
    from services.messages import ENCODING, TOPICS

    from . import replay
    from .reading import NotARecording

    path = Path(args.file)
    if not path.is_file():
        return _error(f"replay: {path}: no such file")
    if not args.speed > 0:
        return _error(f"replay: --speed must be > 0 (inf: as fast as possible), got {args.speed:g}")
    only = set(args.topics.split(",")) if args.topics else set(TOPICS)
    if only - set(TOPICS):
        return _error(f"replay: --topics: unknown {sorted(only - set(TOPICS))} (known: {', '.join(TOPICS)})")
    stop = threading.Event()
    stop_on_signals(stop, (signal.SIGTERM,))
    with Bus() as bus:
        skip = set(TOPICS) - only
        aside: set[str] = set()
        if not args.all_topics:
            # A live planner plans a replayed spec again and a live kinematics flies a replayed
            # plan again: the mission would run twice, mixed on the same keys. They go on the
            # replay keys instead, which no service acts on and the viewer reads.
            alive = _services_alive(bus)
            held = {"spec": "planner", "plan": "kinematics"}
            for topic, service in held.items():
                if service in alive and topic in only:
                    aside.add(topic)
                    print(f"not replaying {topic} on the mission's key: a {service} is running on "
                          f"this bus and would fly the mission again; it goes on "
                          f"{bus.keys.prefix}/replays/<id>/{topic} for viewers (--all-topics sends "
                          f"it on the mission's key)", file=sys.stderr)
        try:
            loaded = replay.load(path, bus.keys.prefix, args.id, skip, aside)
        except NotARecording as err:
            return _error(f"replay: {err}")
        except ValueError as err:
            return _error(f"replay: {err}")
        if not loaded.items:
            return _error(f"replay: {path}: no mission messages to replay")
        publishers = {}
        for item in loaded.items:
            if item.key not in publishers:  # as Bus.put sends: JSON, never dropped when busy
                publishers[item.key] = bus.session.declare_publisher(
                    item.key, encoding=zenoh.Encoding(ENCODING),
                    congestion_control=zenoh.CongestionControl.BLOCK)
        _settle(publishers.values())
        pace = "as fast as possible" if math.isinf(args.speed) else f"at {args.speed:g}x"
        span = loaded.items[-1].offset_ns / 1e9
        print(f"replaying {len(loaded.items)} messages of {', '.join(loaded.missions)}"
              f"{f' as {args.id}' if args.id else ''} ({span:.1f} s of recording) {pace}"
              + ("" if loaded.complete else " [the file is truncated]"), flush=True)
        started = time.monotonic()
        try:
            done = replay.run(loaded.items, lambda key, data: publishers[key].put(data),
                              args.speed, stop)
        except KeyboardInterrupt:
            done = -1
        for p in publishers.values():
            p.undeclare()
    if done < 0:
        print("replay interrupted", file=sys.stderr)
        return 130
    print(f"replayed {done} of {len(loaded.items)} messages in {time.monotonic() - started:.1f} s")
    return 0 if done == len(loaded.items) else 130


def _services_alive(bus, connect: float = 3.0, listen: float = 1.0) -> set[str]:
    """The services on the bus: once this session is linked to someone, the liveliness tokens
    that arrive within `listen` seconds (a query straight after opening the session would
    reach nobody and say "none")."""
    from services.bus import Liveliness

    deadline = time.monotonic() + connect
    while not (bus.session.info.peers_zid() or bus.session.info.routers_zid()):
        if time.monotonic() > deadline:
            return set()
        time.sleep(0.02)
    tokens = bus.watch_services()
    alive: set[str] = set()
    deadline = time.monotonic() + listen
    while (left := deadline - time.monotonic()) > 0:
        item = tokens.get(timeout=left)
        if isinstance(item, Liveliness) and item.alive:
            alive.add(item.service)
    return alive


def _settle(publishers, timeout: float = 3.0) -> None:
    """Wait until someone listens (routing to a new session takes a moment: a put before that
    reaches nobody), then a little more for the others; go on after `timeout` regardless."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if any(p.matching_status.matching for p in publishers):
            time.sleep(0.2)
            return
        time.sleep(0.02)
    print("nobody is subscribed to these keys yet; replaying anyway", file=sys.stderr)


def _recordings(args: argparse.Namespace) -> int:
    from .catalog import listing, recordings_dir, table

    directory = Path(args.dir) if args.dir else recordings_dir()
    if not directory.is_dir():
        return _error(f"recordings: {directory}: no such directory")
    entries = listing(directory)
    if not entries:
        print(f"no recordings in {directory}")
        return 0
    for line in table(entries, directory):
        print(line)
    return 0


def _speed(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None


def register(sub: argparse._SubParsersAction) -> None:
    s = sub.add_parser("recover", help="rewrite a truncated recording (MCAP) into a valid one")
    s.add_argument("file", help="the .mcap file")
    s.add_argument("-o", "--output", help="write here (default: in place, the original kept as "
                                          "FILE.damaged)")
    s.set_defaults(func=_recover)

    s = sub.add_parser("replay", help="republish a recording onto the bus at its original pace")
    s.add_argument("file", help="the .mcap file")
    s.add_argument("--speed", type=_speed, default=1.0,
                   help="pace factor (2 = twice as fast, inf = as fast as possible)")
    s.add_argument("--id", help="publish as this mission id (keys and payloads rewritten)")
    s.add_argument("--topics", help="only these mission topics, comma-separated (e.g. state,plan)")
    s.add_argument("--all-topics", action="store_true",
                   help="send spec and plan even when a planner or kinematics service is running")
    s.set_defaults(func=_replay)

    s = sub.add_parser("recordings", help="list the recordings: mission, time, verdict, size")
    s.add_argument("dir", nargs="?", help="directory (default $FLYALONG_RECORDINGS or recordings/)")
    s.set_defaults(func=_recordings)
