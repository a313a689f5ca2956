"""Reading recordings back, whole or cut short.

`scan()` walks a file record by record, as far as the records are complete, so it reads a
recording whose writer was killed (no summary, no footer, perhaps half a chunk at the end) as
well as a finished one. Chunk CRCs are checked; a damaged chunk is skipped and counted, the
rest is read. `verify()` is the strict check of a finished file (every CRC, the footer).
"""

from __future__ import annotations

import io
import os
import struct
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import MAGIC_SIZE, StreamReader

from services.messages import parse_mission_key

MAGIC = b"\x89MCAP0\r\n"
# Records a reader needs; the rest (indexes, statistics, summary offsets) is rebuilt on writing.
WANTED = {Opcode.HEADER, Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE, Opcode.CHUNK,
          Opcode.ATTACHMENT, Opcode.METADATA, Opcode.FOOTER}


# What scan() reads: a path, the bytes of a file, or a binary file open at its start.
Source = str | Path | bytes | BinaryIO


class NotARecording(ValueError):
    pass


def mission_key(topic: str) -> tuple[str, str] | None:
    """(mission id, topic) of a channel that carries a mission key
    (`<prefix>/missions/<id>/<topic>`, whatever the prefix); None for the Foxglove ones."""
    return parse_mission_key(topic)


@dataclass
class Recorded:
    """One message as a recording holds it."""

    topic: str
    schema: str  # schema name ("" if none)
    log_time: int
    publish_time: int
    sequence: int
    data: bytes
    channel_id: int


@dataclass
class Scan:
    """What `scan()` found, filled in as its iterator is consumed."""

    header: Header | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    attachments: list[Attachment] = field(default_factory=list)
    metadata: list[Metadata] = field(default_factory=list)
    footer: bool = False  # the file was finished
    valid_bytes: int = 0  # where the last complete record ends
    size: int = 0
    damaged: list[str] = field(default_factory=list)  # records that failed their checks

    @property
    def truncated_bytes(self) -> int:
        return 0 if self.footer else self.size - self.valid_bytes

    def meta(self, name: str) -> dict[str, str]:
        for m in self.metadata:
            if m.name == name:
                return dict(m.metadata)
        return {}


def _records(raw: bytes) -> list:
    """The record(s) in one complete raw record (a chunk gives what it holds), CRC checked."""
    out = []
    try:
        for r in StreamReader(io.BytesIO(raw), skip_magic=True, validate_crcs=True).records:
            out.append(r)
    except EndOfFile:
        pass  # the end of this one record (a footer also looks for the closing magic)
    return out


def scan(source: Source, into: Scan | None = None) -> Iterator[Recorded]:
    """Every message of the file in file order (the order it was written), tolerating a cut-off
    end. `source` is a path, the file's bytes (an upload) or a binary file open at its start.
    Pass a Scan to learn about schemas, channels, attachments, metadata and damage."""
    found = into if into is not None else Scan()
    with _opened(source) as (f, size, name):
        found.size = size
        if f.read(MAGIC_SIZE) != MAGIC:
            raise NotARecording(f"{name}: not an MCAP file (bad magic)")
        pos = MAGIC_SIZE
        found.valid_bytes = pos
        while True:
            head = f.read(9)
            if len(head) < 9:
                return
            opcode, length = struct.unpack("<BQ", head)
            if opcode not in WANTED:
                if f.seek(length, io.SEEK_CUR) > found.size:
                    return
                pos += 9 + length
                found.valid_bytes = pos
                continue
            body = f.read(length)
            if len(body) < length:
                return  # cut off inside this record: it is lost, the ones before are whole
            pos += 9 + length
            found.valid_bytes = pos
            try:
                records = _records(head + body)
            except Exception as err:  # noqa: BLE001 - damaged bytes fail in any codec's own way
                found.damaged.append(f"{Opcode(opcode).name} at byte {pos - 9 - length}: {err}")
                continue
            for r in records:
                if isinstance(r, Message):
                    ch = found.channels.get(r.channel_id)
                    if ch is None:
                        found.damaged.append(f"message on unknown channel {r.channel_id}")
                        continue
                    schema = found.schemas.get(ch.schema_id)
                    yield Recorded(ch.topic, schema.name if schema else "", r.log_time,
                                   r.publish_time, r.sequence, r.data, r.channel_id)
                elif isinstance(r, Schema):
                    found.schemas[r.id] = r
                elif isinstance(r, Channel):
                    found.channels[r.id] = r
                elif isinstance(r, Attachment):
                    found.attachments.append(r)
                elif isinstance(r, Metadata):
                    found.metadata.append(r)
                elif isinstance(r, Header):
                    found.header = r
                elif isinstance(r, Footer):
                    found.footer = f.read(MAGIC_SIZE) == MAGIC
                    if found.footer:
                        found.valid_bytes = pos + MAGIC_SIZE
                    return


@contextmanager
def _opened(source: Source) -> Iterator[tuple[BinaryIO, int, str]]:
    """(file, size, name for messages) of a scan's source; a file the caller opened stays open."""
    if isinstance(source, bytes | bytearray | memoryview):
        yield io.BytesIO(source), len(source), "the recording"
    elif isinstance(source, str | Path):
        with open(source, "rb") as f:
            yield f, os.fstat(f.fileno()).st_size, str(source)
    else:
        start = source.tell()
        size = source.seek(0, io.SEEK_END)
        source.seek(start)
        yield source, size, str(getattr(source, "name", "the recording"))


def read_all(path: str | Path) -> tuple[list[Recorded], Scan]:
    info = Scan()
    messages = list(scan(path, info))
    return messages, info


def verify(path: str | Path) -> int:
    """The strict check of a finished recording: every chunk CRC and the data-section CRC
    (mcap's own NonSeekingReader with validate_crcs), then the summary through the seeking
    reader. Returns the number of messages; raises on any problem."""
    from mcap.reader import NonSeekingReader, make_reader

    with open(path, "rb") as f:
        count = sum(1 for _ in NonSeekingReader(f, validate_crcs=True).iter_messages(log_time_order=False))
    with open(path, "rb") as f:
        summary = make_reader(f, validate_crcs=True).get_summary()
    if summary is None or summary.statistics is None:
        raise McapError(f"{path}: no summary section")
    if summary.statistics.message_count != count:
        raise McapError(f"{path}: statistics say {summary.statistics.message_count} messages, "
                        f"the data section holds {count}")
    return count
