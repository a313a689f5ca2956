"""mcap's own Writer with a lean `add_message`, and the chunk compression the recorder uses.

`mcap.writer.Writer.add_message` builds a `Message` record object and writes it field by
field through `RecordBuilder` (a struct.pack and a BytesIO write per field, then a seek back
for the length): ~25 us a message here, more than the rest of the recorder's work on it.
`LeanWriter.add_message` writes the same record with one prebuilt struct and keeps the same
statistics and message index as mcap's writer, into mcap's own chunk builder, and each
chunk's message indexes in one struct.pack each; everything else (schemas, channels, chunks,
summary, footer) is mcap's code. `CompiledWriter` does the same per message in one call
(native/mcap_chunk.cpp's ChunkRecords holds the chunk's records, its indexes and the
statistics, behind mcap's ChunkBuilder interface); `open_writer` gives it where the compiled
part is built, else LeanWriter. The file is the same, byte for byte, from all three
(tests/test_recorder_writer.py writes the same stream through each).

It reaches into the Writer's private state (`_Writer__...`): pyproject.toml pins mcap to the
minor versions this was checked against, and the byte-for-byte test fails if a new one
lays its state out differently.
"""

from __future__ import annotations

import struct
import threading
from itertools import chain
from typing import Any

import mcap.writer
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import MessageIndex
from mcap.writer import Writer

from services import native

# zstd level for the chunks. bench/recorder.py measures the levels on a 1 kHz stream of states
# and clearances (64 KiB chunks): level 1 compresses about twice as fast as the default 3 and,
# on this JSON, as well or better (ratio ~4.0 against ~3.8); -1 and lower are faster still
# but the file is nearly twice as large. Any level reads back the same.
ZSTD_LEVEL = 1
# Its match finder's hash table: 2^12 entries where level 1 has 2^14. A chunk of these JSON
# lines repeats itself within a few lines, and the smaller table stays in the L1 cache:
# bench/recorder.py, the whole recording ~5 % faster at the same size (one chunk compressed
# alone: ~11 % faster, ratio 4.22 against 4.18; 2^11 loses ratio, 4.05).
ZSTD_HASH_LOG = 12

_MESSAGE_HEAD = struct.Struct("<BQHIQQ")  # opcode, record length, channel, sequence, log, publish
_MESSAGE_OPCODE = 0x05
_MESSAGE_FIXED = 2 + 4 + 8 + 8  # the record's fields before its data


def compressor(level: int = ZSTD_LEVEL, hash_log: int | None = ZSTD_HASH_LOG) -> zstandard.ZstdCompressor:
    """zstd at `level`, its hash table of 2^`hash_log` entries (None: the level's own)."""
    if hash_log is None:
        return zstandard.ZstdCompressor(level=level)
    params = zstandard.ZstdCompressionParameters.from_level(level, hash_log=hash_log)
    return zstandard.ZstdCompressor(compression_params=params)


class KeptZstd:
    """mcap's writer compresses each chunk with `zstandard.compress(data)`, which makes a new
    compression context every call: most of the time the compression takes. One context per
    thread, kept, at `ZSTD_LEVEL` and `ZSTD_HASH_LOG` (or those given)."""

    def __init__(self, level: int = ZSTD_LEVEL, hash_log: int | None = ZSTD_HASH_LOG) -> None:
        self.level = level
        self.hash_log = hash_log
        self._local = threading.local()

    def compress(self, data: bytes) -> bytes:
        cctx = getattr(self._local, "cctx", None)
        if cctx is None:
            cctx = self._local.cctx = compressor(self.level, self.hash_log)
        return cctx.compress(data)


mcap.writer.zstandard = KeptZstd()  # type: ignore[assignment] # the writer's only use of it


class _LeanMessageIndex(MessageIndex):
    """A chunk's index of one channel, written in one struct.pack (mcap's writes each entry's
    two numbers through a call each)."""

    def write(self, stream: RecordBuilder) -> None:
        n = 2 * len(self.records)
        stream.write(struct.pack(f"<BQHI{n}Q", Opcode.MESSAGE_INDEX, 2 + 4 + 8 * n, self.channel_id,
                                 8 * n, *chain.from_iterable(self.records)))


class LeanWriter(Writer):
    """mcap.writer.Writer (chunked), `add_message` without a record object per message."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        if self._Writer__chunk_builder is None:  # type: ignore[attr-defined]
            raise ValueError("LeanWriter writes chunked files only (use_chunking=True)")
        self._chunk = self._Writer__chunk_builder  # type: ignore[attr-defined]
        self._stats = self._Writer__statistics  # type: ignore[attr-defined]
        self._chunk_size = self._Writer__chunk_size  # type: ignore[attr-defined]

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                    sequence: int | None = 0) -> None:
        """Writer.add_message; `sequence` None: the channel's count of messages so far (0, 1,
        2, ... on each channel, as a recording numbers them)."""
        # What Writer.add_message and ChunkBuilder.add_message do, in their order.
        stats = self._stats
        if stats.message_count == 0 or log_time < stats.message_start_time:
            stats.message_start_time = log_time
        if log_time > stats.message_end_time:
            stats.message_end_time = log_time
        counts = stats.channel_message_counts
        if sequence is None:
            sequence = counts[channel_id]
        counts[channel_id] += 1
        stats.message_count += 1
        chunk = self._chunk
        if chunk.num_messages == 0 or log_time < chunk.message_start_time:
            chunk.message_start_time = log_time
        if log_time > chunk.message_end_time:
            chunk.message_end_time = log_time
        index = chunk.message_indices.get(channel_id)
        if index is None:
            index = chunk.message_indices[channel_id] = _LeanMessageIndex(channel_id, [])
        buffer = chunk.record_writer._buffer  # a new BytesIO after every chunk
        index.records.append((log_time, buffer.tell()))
        chunk.num_messages += 1
        buffer.write(_MESSAGE_HEAD.pack(_MESSAGE_OPCODE, _MESSAGE_FIXED + len(data), channel_id,
                                        sequence, log_time, publish_time))
        buffer.write(data)
        if buffer.tell() > self._chunk_size:
            self._Writer__finalize_chunk()  # type: ignore[attr-defined]

    def channel_counts(self) -> dict[int, int]:
        """Messages written so far on each channel that has any."""
        return dict(self._stats.channel_message_counts)


class _Index:
    """A chunk's MessageIndex of one channel, its record already written (ChunkRecords)."""

    def __init__(self, record: bytes) -> None:
        self.record = record

    def write(self, stream: RecordBuilder) -> None:
        stream.write(self.record)


class _CompiledChunk:
    """mcap's ChunkBuilder, as the Writer uses it, over a native ChunkRecords."""

    def __init__(self, records: Any) -> None:
        self.records = records

    @property
    def count(self) -> int:
        return self.records.size

    @property
    def num_messages(self) -> int:
        return self.records.messages

    @property
    def message_start_time(self) -> int:
        return self.records.start

    @property
    def message_end_time(self) -> int:
        return self.records.end

    @property
    def message_indices(self) -> dict[int, _Index]:
        return {cid: _Index(record) for cid, record in self.records.indexes()}

    def end(self) -> bytes:
        return self.records.take()

    def add_channel(self, channel: Any) -> None:
        self._raw(channel)

    def add_schema(self, schema: Any) -> None:
        self._raw(schema)

    def _raw(self, record: Any) -> None:
        builder = RecordBuilder()
        record.write(builder)
        self.records.raw(builder.end())

    def add_message(self, message: Any) -> None:
        raise TypeError("CompiledWriter.add_message writes the messages")

    def reset(self) -> None:
        self.records.reset()


class CompiledWriter(LeanWriter):
    """LeanWriter with each message written by one native call (ChunkRecords), its statistics
    kept there and handed to mcap's at `finish`."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._records = native.ChunkRecords(self._chunk_size)
        self._chunk = self._Writer__chunk_builder = _CompiledChunk(self._records)  # type: ignore[attr-defined]

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                    sequence: int | None = 0) -> None:
        if self._records.add(channel_id, log_time, data, publish_time,
                             -1 if sequence is None else sequence):
            self._Writer__finalize_chunk()  # type: ignore[attr-defined]

    def channel_counts(self) -> dict[int, int]:
        return dict(self._records.channel_counts())

    def finish(self) -> None:
        r, stats = self._records, self._stats
        stats.message_count = r.message_count
        stats.message_start_time, stats.message_end_time = r.stats_start, r.stats_end
        stats.channel_message_counts.clear()
        stats.channel_message_counts.update(r.channel_counts())
        super().finish()


def open_writer(stream: Any, **kwargs: Any) -> LeanWriter:
    """The recorder's writer: CompiledWriter where the compiled part is built, else LeanWriter
    (its oracle)."""
    return (CompiledWriter if native.available() else LeanWriter)(stream, **kwargs)
