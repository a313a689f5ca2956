"""`flyalong recordings`: the recordings in a directory, one line each.

A finished file is summarised from its summary section and metadata (no message is read); a
file cut short is scanned to the end of its last whole record (and marked so: `flyalong
recover` makes it whole). A recording taken over from another recorder says so
(`[handed over from recorder/…]`), and a mission that no recorder could write is listed from
the note its recorder left once it could write again (`<id>-<time>.not-recorded.json`).
"""

from __future__ import annotations

import datetime as dt
import json
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import pydantic_core
from mcap.reader import make_reader

from services.settings import Settings

from .clock import Outcome
from .reading import NotARecording, Scan, mission_key, scan


def recordings_dir(env: Mapping[str, str] | None = None) -> Path:
    """Where the recorder writes: FLYALONG_RECORDINGS, else `recordings/` in the working directory."""
    return Settings.from_env(env).RECORDINGS


@dataclass
class Entry:
    path: Path
    mission_id: str
    start_ns: int  # first log time (0: none)
    end_ns: int
    messages: int
    size: int
    status: str  # completed / failed / cancelled / unfinished
    verdict: str  # safe / clearance-violated / collision / unchecked
    reason: str
    state: str  # "ok", "truncated", "unreadable: ..."
    gap: str = ""  # what the file misses of the mission (it started late)
    handed_over_from: str = ""  # the recorder it took the mission over from
    not_recorded: str = ""  # a note's: why no recorder wrote the mission

    @property
    def started(self) -> str:
        if not self.start_ns:
            return "-"
        return dt.datetime.fromtimestamp(self.start_ns / 1e9).strftime("%Y-%m-%d %H:%M:%S")

    @property
    def duration(self) -> float:
        return (self.end_ns - self.start_ns) / 1e9 if self.start_ns else 0.0


def _mission_of(topics: list[str]) -> str:
    for t in topics:
        key = mission_key(t)
        if key is not None:
            return key[0]
    return "?"


def describe(path: Path) -> Entry:
    size = path.stat().st_size
    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            if summary is not None and summary.statistics is not None:
                meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
                mission = meta.get("flyalong.mission", {}).get("mission_id") or _mission_of(
                    [c.topic for c in summary.channels.values()])
                result = meta.get("flyalong.result", {})
                st = summary.statistics
                return Entry(path, mission, st.message_start_time, st.message_end_time,
                             st.message_count, size, result.get("status", "unfinished"),
                             result.get("verdict", "unchecked"), result.get("reason", ""), "ok",
                             result.get("gap", ""), result.get("handed_over_from", ""))
    except Exception:  # noqa: BLE001 - no footer, no summary, too short: scanned below
        pass
    return _describe_unfinished(path, size)


def _describe_unfinished(path: Path, size: int) -> Entry:
    info = Scan()
    outcome = Outcome()
    first = last = count = 0
    count_states = 0
    try:
        for m in scan(path, info):
            count += 1
            first = first or m.log_time
            last = max(last, m.log_time)
            key = mission_key(m.topic)
            topic = key[1] if key else ""
            if topic in ("events", "summary", "verdict") or (topic == "state" and not count_states):
                try:
                    doc = pydantic_core.from_json(m.data)
                except ValueError:
                    continue
                outcome.see(topic, doc if isinstance(doc, dict) else None)
                count_states += topic == "state"
    except (NotARecording, OSError) as err:
        return Entry(path, "?", 0, 0, 0, size, "", "", "", f"unreadable: {err}")
    mission = info.meta("flyalong.mission").get("mission_id") or _mission_of(
        [c.topic for c in info.channels.values()])
    state = "ok" if info.footer else "truncated"
    return Entry(path, mission, first, last, count, size, outcome.status or "unfinished",
                 outcome.verdict or "unchecked", outcome.reason, state, outcome.gap)


NOTE = ".not-recorded.json"


def write_note(directory: Path, mission_id: str, recorder: str, reason: str, at: float,
               status: str = "", verdict: str = "") -> Path:
    """Leave word that `mission_id` is not recorded (why, since when, and its outcome if it had
    one), beside the recordings: `flyalong recordings` lists it. Raises OSError."""
    stamp = time.strftime("%Y%m%d-%H%M%S", time.localtime(at))
    path, n = directory / f"{mission_id}-{stamp}{NOTE}", 1
    while path.exists():
        n += 1
        path = directory / f"{mission_id}-{stamp}-{n}{NOTE}"
    part = path.with_name(path.name + ".part")  # whole or not there (a crash mid-write)
    part.write_text(json.dumps({"mission_id": mission_id, "recorder": recorder, "reason": reason,
                                "at": at, "status": status, "verdict": verdict}) + "\n")
    part.replace(path)
    return path


def describe_note(path: Path) -> Entry:
    try:
        note = json.loads(path.read_text())
        at = round(float(note["at"]) * 1e9)
        return Entry(path, str(note["mission_id"]), at, at, 0, path.stat().st_size,
                     str(note.get("status") or "unfinished"), str(note.get("verdict") or "unchecked"),
                     "", "ok", not_recorded=str(note.get("reason") or "no reason given"))
    except (OSError, ValueError, KeyError, TypeError) as err:
        return Entry(path, "?", 0, 0, 0, 0, "", "", "", f"unreadable: {err}")


def listing(directory: Path) -> list[Entry]:
    files = sorted(p for p in directory.rglob("*.mcap") if p.is_file())
    notes = sorted(p for p in directory.rglob(f"*{NOTE}") if p.is_file())
    entries = [describe(p) for p in files] + [describe_note(p) for p in notes]
    return sorted(entries, key=lambda e: (e.start_ns, str(e.path)))


def human_size(n: int) -> str:
    size = float(n)
    for unit in ("B", "KiB", "MiB", "GiB"):
        if size < 1024 or unit == "GiB":
            return f"{size:.0f} {unit}" if unit == "B" else f"{size:.1f} {unit}"
        size /= 1024
    return f"{n} B"


def table(entries: list[Entry], root: Path) -> list[str]:
    lines = [f"{'mission':<24} {'started':<19} {'duration':>9} {'status':<26} {'verdict':<18} "
             f"{'messages':>9} {'size':>10}  file"]
    for e in entries:
        status = e.status + (f" ({e.reason})" if e.reason else "")
        if e.state != "ok":
            status += " [truncated]" if e.state == "truncated" else f" [{e.state}]"
        if e.gap:
            status += f" [{e.gap}]"
        if e.handed_over_from:
            status += f" [handed over from {e.handed_over_from}]"
        if e.not_recorded:
            status += f" [not recorded: {e.not_recorded}]"
        try:
            name = str(e.path.relative_to(root))
        except ValueError:
            name = str(e.path)
        lines.append(f"{e.mission_id:<24} {e.started:<19} {e.duration:>8.1f}s {status:<26} "
                     f"{e.verdict:<18} {e.messages:>9} {human_size(e.size):>10}  {name}")
    return lines
