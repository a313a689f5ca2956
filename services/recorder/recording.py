"""One mission's MCAP file (and, for the recorder service, its CSV text log), written as the
mission's messages arrive.

Layout (docs/recording.md): one channel per mission key, topic = the full key
(`<prefix>/missions/<id>/<topic>`), JSON payloads exactly as they travelled, schema = the
message class name with its JSON schema; then the Foxglove channels derived from them.

Crash safety: small chunks, and a flush (the chunk in progress is closed and written, the file
buffer handed to the OS) at least every `flush_interval` seconds, so a killed process loses at
most that much; `close()` writes the summary section (indexes, statistics) and the footer.
A file cut short is made whole again by `services.recorder.recover`.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable
from pathlib import Path

import pydantic_core
from mcap.writer import CompressionType, Writer
from pydantic import BaseModel

from services.bus import encode
from services.bus.keys import Keys

from .clock import LogClock, Outcome
from .foxglove import (
    FrameTree,
    ProbeTrace,
    base_only_transforms,
    description_for_foxglove,
    planned_path,
    urdf_root_link,
)
from .schemas import FOXGLOVE_CHANNELS, MODELS, model_schema
from .textlog import TextLog, csv_row_json

CHUNK_SIZE = 64 * 1024  # bytes: a chunk is lost whole if the process dies before it is written
FLUSH_INTERVAL = 0.5  # s: half the one-second crash budget, the rest covers queueing
# Transforms for Foxglove at most this often (per simulated second): a 3D view draws ~60 frames
# a second, and at 1 kHz the transforms would be the largest part of the file. The states
# themselves are all recorded; a mission at <= 100 Hz (the paper's) gets a transform per state.
FOXGLOVE_RATE_HZ = 100.0
PROFILE = ""  # no MCAP profile: JSON channels with JSON schemas need none
LIBRARY = "flyalong-recorder"


# What a payload that is not the message its key says raises while Foxglove extras are derived.
MALFORMED = (KeyError, TypeError, ValueError, IndexError)


class RecordingError(RuntimeError):
    """The recording cannot be written (disk full, unwritable directory, ...): says which file
    and why. `cause` is the OSError."""

    def __init__(self, path: Path, cause: OSError, action: str = "write") -> None:
        why = cause.strerror or str(cause)
        super().__init__(f"cannot {action} {path}: {why}"
                         + (f" (errno {cause.errno})" if cause.errno else ""))
        self.path = path
        self.cause = cause


def _parse(topic: str, payload: bytes) -> dict | None:
    """The payload as JSON, None if it is none (it is recorded all the same). A clearance is
    only needed for its `t` (the third field): its head is parsed, not its pair list, which is
    a fifth of the recorder's time per message at 1 kHz."""
    try:
        if topic == "clearance":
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
    `tick()` now and then when none arrive (flushes on time); `close()` at the end.

    `clock` (seconds, monotonic) times the flushes, its own and the text log's; the log times
    in the file are the mission's (`LogClock`), whatever this clock says."""

    def __init__(self, path: str | Path, mission_id: str, prefix: str = "flyalong",
                 text_log: str | Path | None = None, recorder: str = "",
                 chunk_size: int = CHUNK_SIZE, flush_interval: float = FLUSH_INTERVAL,
                 foxglove_rate_hz: float | None = FOXGLOVE_RATE_HZ,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.path = Path(path)
        self.mission_id = mission_id
        self.keys = Keys(prefix)
        self.flush_interval = flush_interval
        self.monotonic = clock
        self.clock = LogClock()
        self.outcome = Outcome()
        self.messages = 0  # bus messages written (the Foxglove ones not counted)
        self.closed = False
        self.frames: FrameTree | None = None
        self.frames_tried = False
        self.trace = ProbeTrace()
        self.foxglove_rate_hz = foxglove_rate_hz  # None: a transform for every state
        self._tf_slot = -1
        self._untransformed: tuple[dict, int, int] | None = None  # the last state left out
        self.text_log_path = Path(text_log) if text_log is not None else None
        self.text_log: TextLog | None = None
        self._seq: dict[int, int] = {}
        self._last_flush = clock()
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = open(self.path, "wb")
        except OSError as err:
            raise RecordingError(self.path, err, "create") from err
        try:
            self._writer = Writer(self._file, chunk_size=chunk_size,
                                  compression=CompressionType.ZSTD, enable_data_crcs=True)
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
        for topic, (name, schema_doc) in FOXGLOVE_CHANNELS.items():
            schema = w.register_schema(name, "jsonschema", json.dumps(schema_doc).encode())
            ids[topic] = w.register_channel(topic, "json", schema)
        return ids

    # --- writing ----------------------------------------------------------------------------

    def write(self, topic: str, payload: bytes, received_ns: int | None = None) -> None:
        """One message of the mission, `topic` one of services.bus.keys.TOPICS, `payload` its
        bytes as on the bus. Raises RecordingError when the file cannot be written."""
        if self.closed:
            raise RecordingError(self.path, OSError(0, "the recording is closed"))
        if topic not in MODELS:
            raise ValueError(f"unknown mission topic {topic!r}")
        received_ns = time.time_ns() if received_ns is None else received_ns
        message = _parse(topic, payload)
        log_ns = self.clock(topic, message, received_ns)
        self.outcome.see(topic, message)
        try:
            self._add(topic, log_ns, payload, received_ns)
            self.messages += 1
            if message is not None:
                self._derive(topic, message, log_ns, received_ns)
            if self.monotonic() - self._last_flush >= self.flush_interval:
                self.flush()
        except OSError as err:
            raise self._error(err) from err

    def _add(self, channel: str, log_ns: int, data: bytes, publish_ns: int) -> None:
        cid = self.channels[channel]
        seq = self._seq.get(cid, 0)
        self._seq[cid] = seq + 1
        self._writer.add_message(cid, log_time=log_ns, data=data, publish_time=publish_ns,
                                 sequence=seq)

    def _add_json(self, channel: str, log_ns: int, doc: dict, publish_ns: int) -> None:
        self._add(channel, log_ns, pydantic_core.to_json(doc), publish_ns)

    def _derive(self, topic: str, m: dict, log_ns: int, received_ns: int) -> None:
        try:
            if topic == "state":
                self._state(m, log_ns, received_ns)
            elif topic == "spec" and not self.frames_tried:
                self._spec(m, log_ns, received_ns)
            elif topic == "plan" and isinstance(m.get("path"), list):
                self._add_json("/scene/planned_path", log_ns, planned_path(m, log_ns), received_ns)
            elif topic == "summary":
                self._end_of_stream(received_ns)
        except MALFORMED:
            pass  # a payload that is not the message it should be: kept, not drawn

    def _state(self, m: dict, log_ns: int, received_ns: int) -> None:
        t = float(m["t"])
        slot = self._tf_slot + 1 if self.foxglove_rate_hz is None else \
            math.floor(t * self.foxglove_rate_hz + 1e-6)
        if slot != self._tf_slot:
            self._tf_slot = slot
            self._transforms(m, log_ns, received_ns)
        else:
            self._untransformed = (m, log_ns, received_ns)
        if self.trace.add(t, m["ee"]["position"]):
            self._add_json("/scene/probe_trace", log_ns, self.trace.update(log_ns), received_ns)
        if self.text_log_path is not None:
            if self.text_log is None:
                self.text_log = TextLog(self.text_log_path, len(m["q"]), max_delay=self.flush_interval,
                                        clock=self.monotonic)
            self.text_log.add_row(csv_row_json(m))

    def _transforms(self, m: dict, log_ns: int, received_ns: int) -> None:
        tf = self.frames.transforms(m, log_ns) if self.frames else base_only_transforms(m, log_ns)
        self._add_json("/tf", log_ns, tf, received_ns)
        self._untransformed = None

    def _end_of_stream(self, received_ns: int) -> None:
        """At the summary (or the close): the last state's transforms and the whole trace, so
        the recording ends on the final pose exactly."""
        try:
            if self._untransformed is not None:
                self._transforms(*self._untransformed)
            if self.trace.pending:
                ns = self.clock.last_ns
                self._add_json("/scene/probe_trace", ns, self.trace.update(ns), received_ns)
        except MALFORMED:
            self._untransformed = None

    def _spec(self, m: dict, log_ns: int, received_ns: int) -> None:
        """The robot description (attachment, metadata, /robot_description) and the frame tree,
        from the first spec; a robot that cannot be loaded only loses the Foxglove extras."""
        from services.messages import MissionSpec
        from services.robot import RobotModelError, load_robot, resolve_urdf

        self.frames_tried = True
        try:  # reading the models: an OSError here is no recording error
            spec = MissionSpec.model_validate(m)
            robot = load_robot(spec.robot, spec.ee_frame)
            urdf, urdf_time = robot.urdf.read_bytes(), robot.urdf.stat().st_mtime_ns
            description = description_for_foxglove(robot.urdf)
        except (ValueError, RobotModelError, OSError):
            return
        static: list[tuple[str, str, list[float]]] = []
        target: tuple[Path, bytes, int, str] | None = None
        if spec.target is not None:
            try:
                target_urdf = resolve_urdf(spec.target.model)
                target = (target_urdf, target_urdf.read_bytes(), target_urdf.stat().st_mtime_ns,
                          description_for_foxglove(target_urdf))
                pose = spec.target.pose.to_pose()
                static.append(("world", urdf_root_link(target[1].decode()), [*pose.position,
                                                                              *pose.quaternion]))
            except (RobotModelError, OSError, UnicodeDecodeError):
                target = None
        self.frames = FrameTree(robot, static)
        w = self._writer
        w.add_attachment(create_time=urdf_time, log_time=log_ns, name=robot.urdf.name,
                         media_type="application/xml", data=urdf)
        w.add_metadata("flyalong.robot", {
            "name": robot.name, "urdf": str(robot.urdf), "attachment": robot.urdf.name,
            "ee_frame": robot.ee_frame, "base_frame": self.frames.base,
            "joints": ",".join(robot.joint_names), "frame_topic": "/tf",
            "description_topic": "/robot_description"})
        self._add_json("/robot_description", log_ns, {"data": description}, received_ns)
        if target is not None:
            path, data, created, text = target
            w.add_attachment(create_time=created, log_time=log_ns, name=f"target-{path.name}",
                             media_type="application/xml", data=data)
            self._add_json("/target_description", log_ns, {"data": text}, received_ns)

    # --- time and the end -------------------------------------------------------------------

    def flush(self) -> None:
        """Write the chunk in progress and hand everything to the OS (survives a kill -9)."""
        try:
            self._writer.flush()
            if self.text_log is not None:
                self.text_log.flush()
        except OSError as err:
            raise self._error(err) from err
        self._last_flush = self.monotonic()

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
            self._end_of_stream(time.time_ns())
            if self.text_log is not None:
                self.text_log.flush()
            self._writer.add_metadata("flyalong.result", {
                **self.outcome.metadata(), "messages": str(self.messages),
                "finished": f"{time.time():.6f}"})
            self._writer.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
        except OSError as err:
            raise self._error(err) from err
        finally:
            self._file.close()

    def _error(self, err: OSError) -> RecordingError:
        """Name the file that failed: the text log's errors carry its name, the MCAP's none."""
        csv = self.text_log_path
        return RecordingError(csv if csv is not None and err.filename == str(csv) else self.path, err)

    def abandon(self) -> None:
        """Close the file as it is, without a footer (after a write error): what was flushed
        stays readable, `flyalong recover` makes it whole."""
        self.closed = True
        try:
            self._file.close()
        except OSError:
            pass


class MissionObserver:
    """`open_recording`'s result: an observer of the in-process pipeline, called
    `(topic, message)` for every message of the mission as the bus would carry it."""

    def __init__(self, path: Path, prefix: str) -> None:
        self.path = path
        self.prefix = prefix
        self.recording: Recording | None = None

    def __call__(self, topic: str, message: BaseModel) -> None:
        if self.recording is None:
            self.recording = Recording(self.path, mission_id_of(message), self.prefix,
                                       recorder="simulate")
        self.recording.write(topic, encode(message))

    def close(self) -> None:
        if self.recording is not None:
            self.recording.close()


def open_recording(path: str | Path, prefix: str = "flyalong") -> MissionObserver:
    """The recording `flyalong simulate` writes: the same file the recorder service writes for
    the same mission (no CSV: the pipeline writes its own states.csv)."""
    return MissionObserver(Path(path), prefix)
