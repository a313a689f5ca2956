"""One mission's MCAP file (and, for the recorder service, its CSV text log), written as the
mission's messages arrive.

Layout (docs/recording.md): one channel per mission key, topic = the full key
(`<prefix>/missions/<id>/<topic>`), JSON payloads exactly as they travelled, schema = the
message class name with its JSON schema; then the Foxglove channels derived from them
(services.recorder.foxglove_channels).

Crash safety: a flush (the chunk in progress is closed and written, the file
buffer handed to the OS) at least every `flush_interval` seconds, so a killed process loses at
most that much; `close()` writes the summary section (indexes, statistics) and the footer.
A file cut short is made whole again by `services.recorder.recover`.
"""

from __future__ import annotations

import errno
import os
import re
import time
from collections.abc import Callable
from pathlib import Path

import pydantic_core
from mcap.writer import CompressionType
from pydantic import BaseModel

from services.messages import Keys, encode

from .clock import LogClock, Outcome
from .foxglove_channels import (
    FED_BY,
    FOXGLOVE_RATE_HZ,
    MALFORMED,
    Attachment,
    ChannelMessage,
    FoxgloveChannels,
    Metadata,
    Record,
)
from .mcap_writer import open_writer
from .schemas import FOXGLOVE_CHANNELS, FOXGLOVE_ENCODING, MODELS, foxglove_schema, model_schema
from .textlog import TextLog, compiled_record

# bytes: mcap's own default. What a killed recorder loses is bounded by the flush below (it
# closes the chunk in progress), not by this: at 100 Hz states a chunk never fills within a
# flush; at 1 kHz one fills in ~0.4 s. bench/recorder.py: ~10 % faster than 64 KiB on the
# 1 kHz stream (fewer chunks, indexes and compressor calls) and ~15 % smaller.
CHUNK_SIZE = 1024 * 1024
FLUSH_INTERVAL = 0.5  # s: half the one-second crash budget, the rest covers queueing
# Rows of the text log written together: each batch opens the file (the paper's append-mode
# log) and costs ~1 ms here; what a crash can lose is bounded by `flush_interval` anyway.
TEXT_LOG_BATCH = 1000
PROFILE = ""  # no MCAP profile: JSON channels with JSON schemas need none
LIBRARY = "flyalong-recorder"


class RecordingError(RuntimeError):
    """The recording cannot be written (disk full, unwritable directory, ...): says which file
    and why. `cause` is the OSError."""

    def __init__(self, path: Path, cause: OSError, action: str = "write") -> None:
        why = cause.strerror or str(cause)
        super().__init__(f"cannot {action} {path}: {why}"
                         + (f" (errno {cause.errno})" if cause.errno else ""))
        self.path = path
        self.cause = cause


# A Clearance as the collision service writes it begins with its mission id (a MissionId has
# no quote or backslash), its seq and its `t`.
_CLEARANCE_HEAD = re.compile(
    rb'\{"mission_id":"[a-z0-9-]*","seq":[0-9]+,'
    rb'"t":(-?(?:0|[1-9][0-9]*)(?:\.[0-9]+)?(?:[eE][-+]?[0-9]+)?),"min_distance":')


def _parse(topic: str, payload: bytes) -> dict | None:
    """The payload as JSON, None if it is none (it is recorded all the same). A clearance is
    only needed for its `t` (the third field): read from its head (a regex, a third of a
    partial parse's time), else its head parsed, never its pair list."""
    try:
        if topic == "clearance":
            match = _CLEARANCE_HEAD.match(payload)
            if match is not None:  # a JSON number: float() reads it as from_json does
                return {"t": float(match.group(1))}
            head = pydantic_core.from_json(payload[:256], allow_partial=True)
            # A complete `t` is followed by `min_distance` (a partial parse may cut a number).
            if isinstance(head, dict) and "min_distance" in head and isinstance(head.get("t"), float):
                return {"t": head["t"]}
        message = pydantic_core.from_json(payload)
    except ValueError:
        return None
    return message if isinstance(message, dict) else None


def mission_id_of(message: BaseModel) -> str:
    """The mission a message belongs to (a MissionSpec names it `id`)."""
    for name in ("mission_id", "id"):
        value = getattr(message, name, None)
        if value:
            return str(value)
    raise ValueError(f"a {type(message).__name__} names no mission")


class Recording:
    """The MCAP file of one mission. `write(topic, payload)` for each message as it arrives;
    `tick()` now and then when none arrive (flushes on time); `close()` at the end."""

    def __init__(self, path: str | Path, mission_id: str, prefix: str = "flyalong",
                 text_log: str | Path | None = None, recorder: str = "",
                 chunk_size: int = CHUNK_SIZE, flush_interval: float = FLUSH_INTERVAL,
                 foxglove_rate_hz: float | None = FOXGLOVE_RATE_HZ,
                 clock: Callable[[], float] = time.monotonic,
                 compression: CompressionType = CompressionType.ZSTD) -> None:
        self.path = Path(path)
        self.monotonic = clock  # times the flushes (its own and the text log's), not the file
        self.mission_id = mission_id
        self.keys = Keys(prefix)
        self.flush_interval = flush_interval
        self.clock = LogClock()
        self.outcome = Outcome()
        self.messages = 0  # bus messages written (the Foxglove ones not counted)
        self.closed = False
        # Which attempt of a retried mission this file holds (services.recorder.archive):
        # written into its result metadata.
        self.attempt_note: dict[str, str] = {}
        # Whence it took the mission over, if from another recorder (services.recorder.archive).
        self.handover_note: dict[str, str] = {}
        self.foxglove = FoxgloveChannels(foxglove_rate_hz)
        self.text_log_path = Path(text_log) if text_log is not None else None
        self.text_log: TextLog | None = None
        self._last_flush = self.monotonic()
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = open(self.path, "wb")
        except OSError as err:
            raise RecordingError(self.path, err, "create") from err
        try:
            self._writer = open_writer(self._file, chunk_size=chunk_size,
                                       compression=compression, enable_data_crcs=True)
            self._writer.start(profile=PROFILE, library=LIBRARY)
            self.channels = self._register()
            self._writer.add_metadata("flyalong.mission", {
                "mission_id": mission_id, "prefix": prefix, "recorder": recorder,
                "started": f"{time.time():.6f}", "log_time": "see docs/recording.md"})
            self._writer.flush()
        except OSError as err:
            self.abandon()
            raise RecordingError(self.path, err, "create") from err

    def _register(self) -> dict[str, int]:
        """Every mission key and every Foxglove channel, registered up front in a fixed order:
        the same ids in every recording, whatever arrives first."""
        w = self._writer
        ids: dict[str, int] = {}
        for topic, model in MODELS.items():
            schema = w.register_schema(model.__name__, "jsonschema", model_schema(model))
            ids[topic] = w.register_channel(self.keys.mission(self.mission_id, topic), "json", schema)
        schemas: dict[type, int] = {}
        for topic, message in FOXGLOVE_CHANNELS.items():
            if message not in schemas:
                schemas[message] = w.register_schema(*foxglove_schema(message))
            ids[topic] = w.register_channel(topic, FOXGLOVE_ENCODING, schemas[message])
        return ids

    # --- writing ----------------------------------------------------------------------------

    def write(self, topic: str, payload: bytes, received_ns: int | None = None) -> None:
        """One message of the mission, `topic` one of services.messages.TOPICS, `payload` its
        bytes as on the bus. Raises RecordingError when the file cannot be written."""
        if self.closed:
            raise RecordingError(self.path, OSError(0, "the recording is closed"))
        if topic not in MODELS:
            raise ValueError(f"unknown mission topic {topic!r}")
        received_ns = time.time_ns() if received_ns is None else received_ns
        record = compiled_record(payload, self.mission_id) if topic == "state" else None
        message, line = (_parse(topic, payload), None) if record is None else record
        log_ns = self.clock(topic, message, received_ns)
        self.outcome.see(topic, message)
        try:
            self._writer.add_message(self.channels[topic], log_ns, payload, received_ns, None)
            self.messages += 1
            if message is not None and topic in FED_BY:  # not a clearance: half the 1 kHz stream
                self._derive(topic, message, log_ns, received_ns, line)
            if self.monotonic() - self._last_flush >= self.flush_interval:
                self.flush()
        except OSError as err:
            raise self._error(err) from err

    def _derive(self, topic: str, m: dict, log_ns: int, received_ns: int,
                line: str | None = None) -> None:
        """What a parsed message of FED_BY adds: its Foxglove records, and a state's text-log row
        (`line`, if the state was read by textlog.compiled_record)."""
        try:
            for r in self.foxglove.feed(topic, m, log_ns, received_ns):
                self._put(r)
        except MALFORMED:
            pass  # a payload that is not the message it should be: kept, not drawn
        if topic != "state" or self.text_log_path is None:
            return
        try:
            if self.text_log is None:
                self.text_log = TextLog(self.text_log_path, len(m["q"]), batch=TEXT_LOG_BATCH,
                                        max_delay=self.flush_interval, clock=self.monotonic,
                                        wheels=len(m.get("wheels") or ()),
                                        target=m.get("target_pose") is not None)
            if line is None:
                self.text_log.add(m)
            else:
                self.text_log.add_line(line)
        except MALFORMED:
            pass  # kept in the MCAP file, no row

    def _put(self, r: Record) -> None:
        if isinstance(r, ChannelMessage):
            self._writer.add_message(self.channels[r.channel], r.log_ns, r.data, r.publish_ns, None)
        elif isinstance(r, Attachment):
            self._writer.add_attachment(create_time=r.create_ns, log_time=r.log_ns, name=r.name,
                                        media_type=r.media_type, data=r.data)
        elif isinstance(r, Metadata):
            self._writer.add_metadata(r.name, r.values)

    def counts(self) -> dict[str, str]:
        """What the file holds: `messages` (every message in it), `mission_messages` (those that
        travelled on the bus) and `messages.<topic>` of each Foxglove channel (the mission
        topics' counts are the outcome's)."""
        topics = {cid: topic for topic, cid in self.channels.items()}
        written = self._writer.channel_counts()
        return {"messages": str(sum(written.values())), "mission_messages": str(self.messages),
                **{f"messages.{topics[cid]}": str(n) for cid, n in sorted(written.items())
                   if topics[cid].startswith("/")}}

    # --- time and the end -------------------------------------------------------------------

    def flush(self) -> None:
        """Write the chunk in progress and hand everything to the OS (survives a kill -9)."""
        try:
            self._writer.flush()
            if self.text_log is not None:
                self.text_log.flush()
            self._still_there()
        except OSError as err:
            raise self._error(err) from err
        self._last_flush = self.monotonic()

    def _still_there(self) -> None:
        """A file deleted while it is written (its directory removed) takes every write and
        keeps none: that is a failure to write, said at the flush (one fstat)."""
        if os.fstat(self._file.fileno()).st_nlink == 0:
            raise OSError(errno.ENOENT, "the file was deleted while it was being written",
                          str(self.path))

    def tick(self, now: float | None = None) -> None:
        """Flush if the last flush is `flush_interval` old (call it when no message comes)."""
        now = self.monotonic() if now is None else now
        if not self.closed and now - self._last_flush >= self.flush_interval:
            self.flush()

    def close(self) -> None:
        """Finish the file: the last trace, the outcome as metadata, summary and footer, fsync."""
        if self.closed:
            return
        self.closed = True
        try:
            for r in self.foxglove.end(self.clock.last_ns, time.time_ns()):
                self._put(r)
            if self.text_log is not None:
                self.text_log.flush()
            self._writer.add_metadata("flyalong.result", {
                **self.outcome.metadata(), **self.counts(), **self.attempt_note,
                **self.handover_note, "finished": f"{time.time():.6f}"})
            self._writer.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
            self._still_there()
        except OSError as err:
            raise self._error(err) from err
        finally:
            self._file.close()
            self._release()

    def _release(self) -> None:
        """Let go of what only writing needs (the writer's indexes, the frame tree, the probe
        trace: megabytes per mission): a finished recording is kept as a record only."""
        self._writer = None  # type: ignore[assignment]
        self.foxglove = None  # type: ignore[assignment]

    def _error(self, err: OSError) -> RecordingError:
        """Name the file that failed: the text log's errors carry its name, the MCAP's none."""
        csv = self.text_log_path
        return RecordingError(csv if csv is not None and err.filename == str(csv) else self.path, err)

    def abandon(self) -> None:
        """Close the file as it is, without a footer (after a write error): what was flushed
        stays readable, `flyalong recover` makes it whole."""
        self.closed = True
        self._release()
        try:
            self._file.close()
        except OSError:
            pass


class MissionObserver:
    """`open_recording`'s result: an observer of the in-process pipeline, called
    `(topic, message)` for every message of the mission as the bus would carry it, or handed
    a message's bytes as they are (`write`: the states and Clearances the compiled loop and
    check write). The first message is the mission's spec (it names the mission)."""

    def __init__(self, path: Path, prefix: str, text_log: Path | None = None) -> None:
        self.path = path
        self.prefix = prefix
        self.text_log = text_log
        self.recording: Recording | None = None

    def __call__(self, topic: str, message: BaseModel) -> None:
        if self.recording is None:
            self.recording = Recording(self.path, mission_id_of(message), self.prefix,
                                       text_log=self.text_log, recorder="simulate")
        self.recording.write(topic, encode(message))

    def write(self, topic: str, payload: bytes) -> None:
        if self.recording is None:
            raise RuntimeError("the recording is not open: its first message names the mission")
        self.recording.write(topic, payload)

    def wrote_text_log(self) -> bool:
        """Whether the text log was begun (a state was recorded)."""
        return self.recording is not None and self.recording.text_log is not None

    def close(self) -> None:
        if self.recording is not None:
            self.recording.close()


def open_recording(path: str | Path, prefix: str = "flyalong",
                   text_log: str | Path | None = None) -> MissionObserver:
    """The recording `flyalong simulate` writes: the same file the recorder service writes for
    the same mission, and with `text_log` its CSV text log there (appended), as the recorder
    service writes it (from each state's line, read once)."""
    return MissionObserver(Path(path), prefix, None if text_log is None else Path(text_log))
