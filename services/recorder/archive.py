"""The recorder's core: one open recording per mission, fed every message of every mission
as it arrives, each finished when its mission is over. No bus here: the service feeds it.

The recorder never knows in advance when a mission ends. A recording is finished when
- the mission has ended (a terminal event, and its summary or `summary_wait` seconds), and the
  collision verdict is known if clearances came (or `verdict_wait` seconds), and nothing more
  has arrived for `linger` seconds (stragglers from slower services); or
- nothing has arrived for `idle` seconds (its services died); or
- the recorder stops; or the same mission id is submitted again after it ended.

A message of a mission whose recording was finished after its end, other than the spec of a
new run, is not recorded (counted and logged once): a mission has one file and one outcome,
the first terminal event. (A kinematics cut off from the bus beyond the lease says its end
once it is back, seconds after the monitor's; a new file of its two messages beside the
mission's would be taken for its recording.)

A mission flown again from its start (its kinematics instance died; a `claimed` or `running`
of a later attempt) goes on in a new file; the earlier attempt's is closed and set apart as
`<name>.attempt<k>.mcap`, so the mission's recording holds the attempt that finished, and the
metadata of each says which attempt it holds.

A recording that cannot be written (disk full, directory not writable, its file deleted, ...)
becomes a `Problem`, reported once per mission (the service hands the mission over to another
recorder, or publishes that it is not recorded: docs/recording.md); the mission's later
messages here are counted as lost, and the recorder goes on with the other missions.

A recording that begins with another recorder's `released` event takes the mission over from
it: its metadata says from whom, when and why (`handed_over_*`), and what it misses (`gap`).
"""

from __future__ import annotations

import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import pydantic_core

from services.messages import TERMINAL, Keys, messages_of

from .recording import FOXGLOVE_RATE_HZ, Recording, RecordingError

LINGER = 1.0
SUMMARY_WAIT = 3.0
VERDICT_WAIT = 10.0
IDLE = 60.0
ENDED_MEMORY = 1000  # missions whose recording finished after their end, remembered


def _event(payload: bytes) -> dict:
    """An event payload's fields as JSON has them, read without validating it ({} if it is no
    JSON object): the archive only asks its kind, service and attempt."""
    try:
        e = pydantic_core.from_json(payload)
    except ValueError:
        return {}
    return e if isinstance(e, dict) else {}


@dataclass
class Problem:
    """A mission whose recording failed here: `error` says which file and why; `messages`
    were written before (in `path`, if any: `flyalong recover` makes it whole), the states up
    to `last_t`; `ended`: the mission's end had come (nothing is left to hand over)."""

    mission_id: str
    error: str
    messages: int = 0
    path: Path | None = None
    ended: bool = False
    last_t: float | None = None
    status: str = ""  # the mission's outcome, if it had come
    verdict: str = ""

    @property
    def detail(self) -> str:
        kept = (f"; the {self.messages} messages before are in {self.path} "
                "(run `flyalong recover` on it)" if self.path is not None and self.messages else "")
        return f"recorder: {self.error}: the rest of this mission is not recorded here{kept}"

    @property
    def where(self) -> str:
        """How far this recorder got, for the recorder that takes over."""
        states = f", states to t={self.last_t:.3f} s" if self.last_t is not None else ""
        return f"after {self.messages} messages{states}"


@dataclass
class _Open:
    recording: Recording
    last: float  # monotonic time of the last message
    ended_at: float | None = None
    attempt: int = 1  # of the kinematics flying it (a retried mission flies again from its start)
    start: dict[str, tuple[bytes, int | None]] = field(default_factory=dict)  # its spec and plan
    earlier: list[str] = field(default_factory=list)  # the files of its earlier attempts


@dataclass
class _Lost:
    """A mission whose recording failed: its messages from then on are counted, not written."""

    error: str
    count: int
    last: float
    counts: dict[str, int] = field(default_factory=dict)  # per topic, before and after the loss
    ended: bool = False  # a terminal event came (not this recorder's own)


class Archive:
    def __init__(self, directory: str | Path, prefix: str = "flyalong", recorder: str = "",
                 text_logs: bool = True, linger: float = LINGER, summary_wait: float = SUMMARY_WAIT,
                 verdict_wait: float = VERDICT_WAIT, idle: float = IDLE,
                 log: Callable[[str], None] = lambda _text: None,
                 clock: Callable[[], float] = time.monotonic,
                 foxglove_rate_hz: float | None = FOXGLOVE_RATE_HZ) -> None:
        self.directory = Path(directory)
        self.keys = Keys(prefix)
        self.prefix = prefix
        self.recorder = recorder
        self.text_logs = text_logs
        self.linger, self.summary_wait = linger, summary_wait
        self.verdict_wait, self.idle = verdict_wait, idle
        self.log = log
        self.clock = clock
        self.foxglove_rate_hz = foxglove_rate_hz
        self.open: dict[str, _Open] = {}
        self.lost: dict[str, _Lost] = {}
        self.finished: list[Recording] = []
        self.closed: list[Recording] = []  # closed, not yet announced
        # mission -> messages not recorded since its recording finished after its end
        self.ended: OrderedDict[str, int] = OrderedDict()
        self._keys: dict[str, tuple[str, str] | None] = {}

    def path_for(self, mission_id: str) -> Path:
        """<dir>/<mission id>-<local start time>.mcap, never an existing file's name."""
        stem = f"{mission_id}-{time.strftime('%Y%m%d-%H%M%S')}"
        path, n = self.directory / f"{stem}.mcap", 1
        while path.exists() or any(r.recording.path == path for r in self.open.values()):
            n += 1
            path = self.directory / f"{stem}-{n}.mcap"
        return path

    def _parse(self, key: str) -> tuple[str, str] | None:
        """keys.parse_mission, remembered: a mission's few keys come thousands of times."""
        try:
            return self._keys[key]
        except KeyError:
            if len(self._keys) > 10_000:
                self._keys.clear()
            parsed = self._keys[key] = self.keys.parse_mission(key)
            return parsed

    def receive(self, key: str, payload: bytes, received_ns: int | None = None) -> list[Problem]:
        parsed = self._parse(key)
        if parsed is None:
            return []
        mission_id, topic = parsed
        messages = messages_of(topic, payload)  # a block: a message a state
        if len(messages) == 1:
            return self._receive(mission_id, topic, messages[0], received_ns)
        return [p for message in messages
                for p in self._receive(mission_id, topic, message, received_ns)]

    def _receive(self, mission_id: str, topic: str, payload: bytes,
                 received_ns: int | None) -> list[Problem]:
        now = self.clock()
        entry = self.open.get(mission_id)
        problems: list[Problem] = []
        if entry is None or topic == "spec":  # (else the stream of a mission being recorded)
            entry, problems = self._entry(mission_id, topic, payload, now, entry)
            if entry is None:
                return problems
        if topic in ("spec", "plan"):
            entry.start[topic] = (payload, received_ns)
        elif topic == "events":
            self._note_handover(entry, payload)
            if entry.recording.outcome.counts.get("state"):
                attempt = self._new_attempt(payload, entry.attempt)
                if attempt is not None:
                    entry, more = self._next_attempt(mission_id, entry, attempt, now)
                    problems += more
                    if entry is None:
                        return problems
        try:
            entry.recording.write(topic, payload, received_ns)
        except RecordingError as err:
            self.open.pop(mission_id)
            entry.recording.abandon()
            return problems + [self._lose(mission_id, err, now, entry.recording)]
        entry.last = now
        if entry.ended_at is None and entry.recording.outcome.terminal:
            entry.ended_at = now
        return problems

    def _entry(self, mission_id: str, topic: str, payload: bytes, now: float,
               entry: _Open | None) -> tuple[_Open | None, list[Problem]]:
        """The open recording a mission's message (its first, or a spec) goes to: a new one
        for a new mission or another run of it, none for a mission whose recording failed
        (the message is counted as lost); and what went wrong on the way."""
        problems: list[Problem] = []
        if entry is not None and topic == "spec" and self._rerun(entry.recording.outcome.counts,
                                                                 entry.recording.outcome.terminal):
            problems += self._finish(mission_id)  # the same id again: a new mission, a new file
            entry = None
        if entry is not None:
            return entry, problems
        if topic == "events" and self._is_artifacts_ready(payload):
            return None, problems  # said of a recording closed already: no new file for it
        if mission_id in self.ended:
            if topic != "spec":  # (a spec: the same id submitted again, a new run)
                if not self.ended[mission_id]:
                    self.log(f"{mission_id}: {topic} after its end and its recording's: not "
                             "recorded (the first end is the outcome)")
                self.ended[mission_id] += 1
                return None, problems
            del self.ended[mission_id]
        lost = self.lost.get(mission_id)
        if lost is not None:
            if not (topic == "spec" and self._rerun(lost.counts, lost.ended)):
                lost.count += 1
                lost.last = now
                lost.counts[topic] = lost.counts.get(topic, 0) + 1
                lost.ended = lost.ended or (topic == "events" and self._ends(payload))
                return None, problems
            del self.lost[mission_id]  # flown again: try again (and report again)
        entry, more = self._new_recording(mission_id, topic, now)
        return entry, problems + more

    def _new_recording(self, mission_id: str, topic: str, now: float) -> tuple[_Open | None, list[Problem]]:
        path = self.path_for(mission_id)
        try:
            recording = Recording(path, mission_id, self.prefix,
                                  text_log=path.with_suffix(".csv") if self.text_logs else None,
                                  recorder=self.recorder, foxglove_rate_hz=self.foxglove_rate_hz,
                                  clock=self.clock)  # its flushes on the archive's time
        except RecordingError as err:
            return None, [self._lose(mission_id, err, now, topic=topic)]
        entry = self.open[mission_id] = _Open(recording, now)
        self.log(f"{mission_id}: recording to {path}")
        return entry, []

    @staticmethod
    def _new_attempt(payload: bytes, current: int) -> int | None:
        """The attempt a kinematics instance claims or starts, if later than `current`: the
        mission is flown again from its start (its earlier flyer died)."""
        e = _event(payload)
        if not (e.get("kind") in ("claimed", "running")
                and str(e.get("service", "")).startswith("kinematics/")):
            return None
        attempt = e.get("attempt")
        return attempt if isinstance(attempt, int) and attempt > current else None

    def _next_attempt(self, mission_id: str, entry: _Open, attempt: int,
                      now: float) -> tuple[_Open | None, list[Problem]]:
        """Close the file of the attempt that was flying as `<name>.attempt<k>.mcap` (and its
        text log beside it), and go on in a new file that starts with the mission's spec and
        plan: the mission's recording holds the attempt that finishes, the earlier ones apart."""
        old = entry.recording
        earlier = old.path.with_name(f"{old.path.stem}.attempt{entry.attempt}.mcap")
        old.attempt_note = {"attempt": str(entry.attempt), "superseded_by_attempt": str(attempt)}
        self.open.pop(mission_id)
        try:
            old.close()
            old.path.replace(earlier)
            if old.text_log_path is not None and old.text_log_path.exists():
                old.text_log_path.replace(earlier.with_suffix(".csv"))
        except (RecordingError, OSError) as err:
            self.log(f"{mission_id}: attempt {entry.attempt}'s file could not be set apart: {err}")
        else:
            self.log(f"{mission_id}: attempt {entry.attempt} kept apart in {earlier}")
        names = [*entry.earlier, earlier.name]
        fresh, problems = self._new_recording(mission_id, "events", now)
        if fresh is None:
            return None, problems
        fresh.attempt = attempt
        fresh.earlier = names
        fresh.recording.attempt_note = {"attempt": str(attempt), "earlier_attempts": ", ".join(names)}
        for topic in ("spec", "plan"):
            if topic in entry.start:
                fresh.start[topic] = entry.start[topic]
                try:
                    fresh.recording.write(topic, *entry.start[topic])
                except RecordingError as err:
                    self.open.pop(mission_id)
                    fresh.recording.abandon()
                    return None, problems + [self._lose(mission_id, err, now, fresh.recording)]
        return fresh, problems

    def _note_handover(self, entry: _Open, payload: bytes) -> None:
        """Another recorder's `released` event in a recording: this one takes the mission
        over from it (the first release noted: the recording began there)."""
        if entry.recording.handover_note:
            return
        e = _event(payload)
        service = str(e.get("service", ""))
        if e.get("kind") != "released" or not service.startswith("recorder/") \
                or service == self.recorder:
            return
        wall = e.get("wall_time")
        entry.recording.handover_note = {
            "handed_over_from": service,
            # The release's own wall time, exactly (it names the event), not rounded.
            "handed_over_at": repr(float(wall)) if isinstance(wall, float | int) else "",
            "handed_over_detail": str(e.get("detail") or "")}

    def missed_start(self, mission_id: str) -> bool:
        """The open recording of the mission lacks its spec although the mission is under way
        (its states come, or it was taken over from another recorder): the planner has it."""
        entry = self.open.get(mission_id)
        if entry is None or entry.recording.outcome.counts.get("spec"):
            return False
        return bool(entry.recording.outcome.counts.get("state") or entry.recording.handover_note)

    @staticmethod
    def _is_artifacts_ready(payload: bytes) -> bool:
        return _event(payload).get("kind") == "artifacts-ready"

    @staticmethod
    def _rerun(counts: dict[str, int], ended: bool) -> bool:
        """Is a spec the start of another run of this mission id? Only once this run has had
        its spec and has ended: messages from different services arrive in any order, so a
        spec may come after the planner's first event, or after a `failed` event of another
        recorder, and still be this run's."""
        return ended and counts.get("spec", 0) > 0

    def _ends(self, payload: bytes) -> bool:
        """A terminal event from anyone but this recorder (its own `io` failure ends nothing)."""
        e = _event(payload)
        return e.get("kind") in TERMINAL and e.get("service") != self.recorder

    def _lose(self, mission_id: str, err: RecordingError, now: float, recording: Recording | None = None,
              topic: str = "") -> Problem:
        seen = dict(recording.outcome.counts) if recording is not None else {}
        if topic:
            seen[topic] = seen.get(topic, 0) + 1
        ended = recording is not None and recording.outcome.terminal
        self.lost[mission_id] = _Lost(str(err), 1, now, seen, ended)
        self.log(f"{mission_id}: {err}")
        if recording is None:
            return Problem(mission_id, str(err))
        o = recording.outcome
        return Problem(mission_id, str(err), recording.messages, recording.path, ended,
                       o.last_state_t, o.status, o.verdict)

    def _done(self, e: _Open, now: float) -> bool:
        if now - e.last >= self.idle:
            return True
        outcome = e.recording.outcome
        if e.ended_at is None or now - e.last < self.linger:
            return False
        if not outcome.summary and now - e.ended_at < self.summary_wait:
            return False
        # The collision verdict: its own message from the collision service, or in the summary.
        waiting_verdict = outcome.counts.get("clearance") and not outcome.collision
        return not (waiting_verdict and now - e.ended_at < self.verdict_wait)

    def tick(self) -> list[Problem]:
        """Flush what is due, finish the missions that are over, forget old losses."""
        now = self.clock()
        problems: list[Problem] = []
        for mission_id, e in list(self.open.items()):
            try:
                e.recording.tick(now)
            except RecordingError as err:
                self.open.pop(mission_id)
                e.recording.abandon()
                problems.append(self._lose(mission_id, err, now, e.recording))
                continue
            if self._done(e, now):
                problems += self._finish(mission_id)
        for mission_id, lost in list(self.lost.items()):
            if now - lost.last >= self.idle:
                self.log(f"{mission_id}: {lost.count} messages were not recorded ({lost.error})")
                del self.lost[mission_id]
        return problems

    def _finish(self, mission_id: str) -> list[Problem]:
        e = self.open.pop(mission_id)
        r = e.recording
        try:
            r.close()
        except RecordingError as err:
            return [self._lose(mission_id, err, self.clock(), r)]
        self.finished.append(r)
        del self.finished[:-100]  # a record for logs and tests, not a history
        if r.outcome.terminal:
            self.ended[mission_id] = 0
            while len(self.ended) > ENDED_MEMORY:
                self.ended.popitem(last=False)
        self.closed.append(r)
        o = r.outcome
        self.log(f"{mission_id}: {o.status or 'unfinished'} ({o.verdict or 'unchecked'}), "
                 f"{r.messages} messages in {r.path}")
        return []

    def take_closed(self) -> list[Recording]:
        """The recordings closed since the last call (the service says so on the bus:
        `artifacts-ready`)."""
        out, self.closed = self.closed, []
        return out

    def close_all(self) -> list[Problem]:
        problems: list[Problem] = []
        for mission_id in list(self.open):
            problems += self._finish(mission_id)
        return problems
