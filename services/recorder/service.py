"""The recorder service: every message of every mission (…/missions/**) into one MCAP file and
one CSV text log per mission, in FLYALONG_RECORDINGS (default `recordings/` in the working
directory). SIGTERM/SIGINT finish every open file.

With several recorders each mission is recorded by one (services.bus.share): the first message
of a mission makes its owner claim it; what comes while the claim settles is held, then
recorded with its arrival time (or dropped, if another recorder's).

A recording that cannot be written (disk full, permissions, its file or directory deleted) is
handed over: the recorder releases the mission (`released`, reason `io`) and the next live
recorder takes it over from there, asking the planner for the spec and plan it missed. With
none to take it, the mission flies on to its own outcome and the recorder says it is not
recorded (`warning`, reason `io`). And while the recorder cannot write in its directory at all
(a probe every PROBE_INTERVAL), it is withdrawn from the recorders' share: it claims no new
mission, so the others record them whole; it takes missions again once it can write
(docs/decisions/0044-recorder-hands-over.md)."""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

from services.bus import Bus, Liveliness, Received, Withdrawal
from services.bus.assign import MEMORY, ranked
from services.bus.pace import IdlePace
from services.bus.service import Service
from services.bus.share import Held
from services.messages import DecodeError, MissionEvent, decode

from .archive import Archive, Problem
from .catalog import recordings_dir, write_note
from .space import probe

SETTLE = 0.3  # s without a message before the recorder stops taking them
SHUTDOWN_DRAIN = 3.0  # s at most (the supervisor waits 5 before SIGKILL)
# Payloads waiting: beyond, publishers are held back (BLOCK), not dropped. Sized when a payload
# was one state (~30 MB); a block of the stream is up to 64 (~100 KB): a bound in bytes is due
# (docs/decisions/0022-blocks-through-the-gate.md, 0023).
INBOX = 20_000
PROBE_INTERVAL = 1.0  # s between two probes of the directory (a 64 KiB file written, removed)
NOTE_WAIT = 60.0  # s a not-recorded mission's note waits for its outcome before it is written


@dataclass
class Unrecorded:
    """A mission this recorder said is not recorded: the note it leaves once it can write."""

    reason: str
    at: float  # unix s, when it was said
    since: float  # monotonic
    status: str = ""  # its outcome, once heard
    verdict: str = ""


class RecorderService(Service):
    name = "recorder"
    niceness = 10

    def __init__(self, bus: Bus, stop: threading.Event, instance: str | None = None,
                 directory: str | Path | None = None) -> None:
        super().__init__(bus, stop, instance)
        self.directory = Path(directory) if directory is not None else recordings_dir()
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
        except OSError as err:  # reported per mission, when one comes; the service stays up
            self.log(f"cannot create the recordings directory {self.directory}: {err}")
        self.archive = Archive(self.directory, bus.keys.prefix, recorder=self.me, log=self.log)
        # Samples wait in Zenoh's own FIFO channel (Rust side) until this thread takes them: no
        # Python callback runs on Zenoh's thread per message, so the GIL stays with the writer
        # (bench/recorder.py: 18k -> 22k messages/s against a callback into an Inbox). FIFO, not
        # ring: a recorder INBOX messages behind holds the publishers back (they publish with
        # congestion control BLOCK) rather than lose anything.
        self.subscriber = bus.channel(bus.keys.all_missions("**"), INBOX)
        self.pace = IdlePace(busy_wait=0.002, idle_wait=0.02)
        # The inbox: this service's membership, and the answers to ask_start.
        self.share_missions(forget_on_end=False)
        # (key, payload, arrival ns) of missions whose claim is settling
        self.held: Held[tuple[str, bytes, int]] = self.hold(lambda m: self.record(*m))
        self.next_probe = 0.0
        self.unwritable: str | None = None  # why nothing can be written here now
        self.said: OrderedDict[str, Unrecorded] = OrderedDict()  # said to be not recorded
        self.ended: OrderedDict[str, None] = OrderedDict()  # missions whose end was heard
        self.notes: dict[str, Unrecorded] = {}  # of those, the notes not yet written
        self.check_space()  # before any claim: a recorder that cannot write takes none
        self.log(f"recording into {self.directory.resolve()}")

    def run(self) -> None:
        try:
            while not self.stop.is_set():
                while (item := self.inbox.get(timeout=0)) is not None:
                    if isinstance(item, Liveliness | Withdrawal):
                        self.share.on_liveliness(item)
                    elif isinstance(item, Received):  # the planner's answer to ask_start
                        self.report(self.archive.receive(item.key, item.payload, time.time_ns()))
                self.drain(wait=0.02 if self.held else 0.1)
                self.held.settle()
                self.report(self.archive.tick())
                self.announce()
                self.check_space()
        finally:
            # What was sent before the stop is kept too: drain until the bus has been quiet a
            # moment (messages still in Zenoh's buffers are not in the channel yet), within the
            # supervisor's grace period.
            self.drain(wait=SETTLE, limit=SHUTDOWN_DRAIN)
            self.report(self.archive.close_all())
            self.announce()
            if self.notes and probe(self.directory) is None:
                self.write_notes(time.monotonic(), final=True)
            self.subscriber.undeclare()

    def drain(self, wait: float, limit: float = 0.05) -> None:
        """Record what has arrived: for up to `limit` seconds (then the caller ticks, so flushes
        never wait for a quiet bus), or until nothing came for `wait` seconds."""
        started = time.monotonic()
        idle_since = started
        while True:
            sample = self.subscriber.try_recv()
            now = time.monotonic()
            if sample is None:
                if now - idle_since >= wait:
                    return
                time.sleep(self.pace.wait())
                continue
            self.pace.heard()
            key = str(sample.key_expr)
            try:
                self.sort(key, sample.payload.to_bytes(), time.time_ns())
            except Exception as err:  # noqa: BLE001 - a bug with one message must not stop the rest
                self.log(f"{key}: not recorded: {err!r}")
            idle_since = now
            if now - started > limit:
                return

    def sort(self, key: str, payload: bytes, received_ns: int) -> None:
        """Recorded if the mission is this recorder's (its claims are followed whoever's)."""
        parsed = self.bus.keys.parse_mission(key)
        if parsed is None:
            self.record(key, payload, received_ns)  # the archive says what it is not
            return
        if parsed[1] == "events":
            e = self.share.event(payload)  # a bad one is recorded as it came, if the mission is ours
            if self.unwritable is not None:  # (every mission has events: looked at on those)
                self.nobody_records(parsed[0])
            note = self.notes.get(parsed[0])
            if note is not None and e is not None and e.terminal and not note.status:
                note.status, note.verdict = e.kind, e.verdict or ""
            if e is not None and e.terminal:  # whoever records it: a handover after it is void
                self.ended[parsed[0]] = None
                while len(self.ended) > MEMORY:
                    self.ended.popitem(last=False)
        elif parsed[1] == "spec":
            self.ended.pop(parsed[0], None)  # the id flown again
        self.held.add(parsed[0], (key, payload, received_ns))

    def nobody_records(self, mission_id: str) -> None:
        """A mission no recorder can take (this one and every other live one are withdrawn, or
        released it): said once, by the first of them in the mission's ranking, so the mission's
        outcome says it is not recorded rather than wait for files that never come."""
        assert self.share is not None
        a = self.share.assigner
        if mission_id in self.said or a.owner(mission_id) is not None:
            return
        able = a.live - a.released.get(mission_id, set())
        if ranked(mission_id, able)[:1] != [self.instance]:
            return
        self.not_recorded(mission_id, f"recorder: {self.unwritable}: the mission is not "
                                      "recorded (no recorder can write it)")

    def not_recorded(self, mission_id: str, detail: str, status: str = "", verdict: str = "") -> None:
        """Tell everyone the mission is not recorded (from here on), and leave a note of it in
        the directory once this recorder can write there (`flyalong recordings` lists it)."""
        note = self.said[mission_id] = self.notes[mission_id] = Unrecorded(
            detail, time.time(), time.monotonic(), status, verdict)
        while len(self.said) > MEMORY:
            self.notes.pop(self.said.popitem(last=False)[0], None)
        self.publish_event(mission_id, "warning", reason="io", detail=note.reason)

    def write_notes(self, now: float, final: bool = False) -> None:
        """The notes due (the mission's outcome heard, or NOTE_WAIT passed; all if `final`),
        while the directory takes them."""
        for mission_id, n in list(self.notes.items()):
            if not (final or n.status or now - n.since >= NOTE_WAIT):
                continue
            try:
                path = write_note(self.directory, mission_id, self.me, n.reason, n.at, n.status,
                                  n.verdict)
            except OSError as err:
                self.log(f"cannot leave the note that it is not recorded: {err}", mission_id)
                return
            del self.notes[mission_id]
            self.log(f"not recorded: noted in {path.name}", mission_id)

    def record(self, key: str, payload: bytes, received_ns: int) -> None:
        parsed = self.bus.keys.parse_mission(key)
        if parsed is not None and (parsed[0] in self.said or self.too_late(parsed, payload)):
            return  # said to be not recorded (here)
        self.report(self.archive.receive(key, payload, received_ns))
        self.ask_for_the_start(key)

    def too_late(self, parsed: tuple[str, str], payload: bytes) -> bool:
        """A mission handed over to this recorder after its end (the recorder that released it
        was behind the bus): nothing of it is left to record. Said once, as not recorded."""
        mission_id, topic = parsed
        if topic != "events" or mission_id not in self.ended or mission_id in self.archive.open:
            return False
        try:
            e = decode(MissionEvent, payload)
        except DecodeError:
            return False
        if e.kind != "released" or not e.service.startswith("recorder/") or e.service == self.me:
            return False
        self.not_recorded(mission_id, f"recorder: {e.service} handed the mission over after it "
                          f"had ended ({e.detail}): the rest of it is not recorded")
        return True

    def ask_for_the_start(self, key: str) -> None:
        """A recording that began without its spec (this recorder started mid-mission): ask the
        planner for the spec and the plan, so the file has them (its states before now are
        not in it; `flyalong recordings` shows the gap)."""
        parsed = self.bus.keys.parse_mission(key)
        # States without a spec: the mission began before this recorder (an event may well
        # come before its spec: that is no sign of a missed start).
        if parsed is None or parsed[1] not in ("state", "events"):
            return
        if self.archive.missed_start(parsed[0]) and self.ask_start(parsed[0]):
            self.log("the mission began before this recording: asking the planner for its "
                     "spec and plan", parsed[0])

    def announce(self) -> None:
        """`artifacts-ready` for every recording closed since: its files are whole from now."""
        for r in self.archive.take_closed():
            self.publish_event(r.mission_id, "artifacts-ready",
                               detail=f"{r.path.name} ({r.messages} messages) and its text log")

    def check_space(self, now: float | None = None, force: bool = False) -> None:
        """Probe the directory now and then (at once if `force`): withdraw from the share
        while nothing can be written there, rejoin once it can."""
        assert self.share is not None
        now = time.monotonic() if now is None else now
        if not force and now < self.next_probe:
            return
        self.next_probe = now + PROBE_INTERVAL
        why = self.unwritable = probe(self.directory)
        if why is not None and not self.share.withdrawn:
            self.share.withdraw()
            self.log(f"{why}: taking no new missions until it can write again")
        elif why is None and self.share.withdrawn:
            self.share.rejoin()
            self.log(f"can write in {self.directory} again: taking missions again")
        if why is None and self.notes:
            self.write_notes(now)

    def report(self, problems: list[Problem]) -> None:
        """The recording's loss, not the mission's: the flight and its outcome go on. Handed
        over to another recorder while there is one and the mission is not over; else the
        mission is not recorded (from here on), and everyone is told."""
        assert self.share is not None
        for p in problems:
            self.check_space(force=True)
            if not p.ended and self.share.can_hand_over(p.mission_id):
                self.share.release(p.mission_id, reason="io",
                                   detail=f"{self.me}: {p.error}: handed over {p.where}")
                self.log(f"handed over to the next recorder ({p.error})", p.mission_id)
                continue
            why = ("the mission had ended" if p.ended else "no other recorder can take it over")
            self.not_recorded(p.mission_id, f"{p.detail} ({why})", p.status, p.verdict)
