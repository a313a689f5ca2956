"""Reading a mission recording (MCAP) into the viewer model.

The recorder's layout: one channel per Zenoh key (`<prefix>/missions/<id>/<topic>`), message
encoding "json", schema named after the message class, payload the message's JSON, exactly
the bytes the bus carried. Other channels (Foxglove's) are skipped. The file is read in the
order it was written by the recorder's own reader (services.recorder.reading.scan), so a
recording cut short by a crash still opens up to its last complete chunk.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

from services.messages import MESSAGES, parse_mission_key
from services.recorder.reading import NotARecording, Scan, Source, scan

from .model import ViewerModel, Watch

SCHEMAS = {*MESSAGES, "CollisionSummary"}


class RecordingError(ValueError):
    """A file that is not a readable MCAP recording."""


mission_topic = parse_mission_key


def read_messages(source: Source) -> Iterator[tuple[str, str, bytes]]:
    """(mission id, topic, payload) of every Flyalong message in the file (a path, its bytes
    or an open binary file), in file order. A truncated tail ends the iteration quietly;
    garbage at the start raises RecordingError."""
    found = Scan()
    seen = 0
    try:
        for m in scan(source, found):
            if m.schema not in SCHEMAS or found.channels[m.channel_id].message_encoding != "json":
                continue
            where = mission_topic(m.topic)
            if where is None:
                continue
            seen += 1
            yield where[0], where[1], m.data
    except (NotARecording, OSError) as err:
        if seen == 0:
            raise RecordingError(f"not a readable MCAP recording: {err}") from None
        # A file that cannot be read on (a disk error): what came before is still good.


def load_recording(model: ViewerModel, source: Path | bytes, name: str | None = None,
                   progress: Callable[[int], None] | None = None,
                   watch: Watch | None = None) -> list[str]:
    """Read a recording into `model`, each mission as "<id> (<file name>)"; returns their view
    ids. The first is shown from its start: in `watch` (the browser that opened it), or, for
    the viewer's own (None), in every browser that has not picked a mission by hand."""
    name = name or (source.name if isinstance(source, Path) else "upload.mcap")
    views: list[str] = []
    for i, (mission_id, topic, payload) in enumerate(read_messages(source)):
        view_id = f"{mission_id} ({name})"
        if view_id not in views:
            views.append(view_id)
            with model.lock:  # a file opened again starts afresh
                model.missions.pop(view_id, None)
        model.ingest(mission_id, topic, payload, view_id=view_id, source=name)
        if progress is not None and i % 5000 == 0:
            progress(i)
    if not views:
        raise RecordingError(f"{name}: no Flyalong mission in this file")
    with model.lock:
        for view_id in views:
            v = model.missions.get(view_id)
            if v is not None and v.status == "recorded" and v.summary is not None:
                v.status, v.verdict_text = v.summary.status, v.summary.verdict
        if views[0] in model.missions:
            model.select(views[0], watch=watch)
    return views


def find_recordings(root: Path, limit: int = 50) -> list[Path]:
    """The newest MCAP files under `root` (a runs/ folder), for the GUI's list."""
    if not root.is_dir():
        return []
    found = []
    for path in root.glob("**/*.mcap"):
        try:
            found.append((path.stat().st_mtime, path))
        except OSError:  # gone since it was listed (a file moved or deleted meanwhile)
            continue
    found.sort(key=lambda f: f[0], reverse=True)
    return [path for _, path in found[:limit]]
