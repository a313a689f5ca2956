"""The recorder's MCAP writers (the lean one, and the compiled one where it is built) write the
very bytes mcap's own Writer writes."""

from __future__ import annotations

import io
import random

import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from services import native
from services.recorder.mcap_writer import CompiledWriter, LeanWriter, open_writer

WRITERS = [LeanWriter, CompiledWriter]


def write(cls: type[Writer], compression: CompressionType, chunk_size: int, seed: int,
          numbered: bool = False) -> bytes:
    """A recording's shape: schemas and channels first, metadata, then messages on several
    channels (log times that go back now and then), flushes, an attachment, more metadata."""
    rng = random.Random(seed)
    out = io.BytesIO()
    w = cls(out, chunk_size=chunk_size, compression=compression, enable_data_crcs=True)
    w.start(profile="", library="test")
    channels = []
    for i in range(4):
        schema = w.register_schema(f"S{i}", "jsonschema", b'{"type": "object"}')
        channels.append(w.register_channel(f"/c{i}", "json", schema))
    w.add_metadata("m", {"a": "1"})
    w.flush()
    t = 1_000_000_000
    seq = dict.fromkeys(channels, 0)
    for n in range(3000):
        cid = rng.choice(channels)
        t += rng.randint(-3_000, 1_000_000)  # mostly forward, sometimes back
        data = bytes(rng.getrandbits(8) for _ in range(rng.randint(0, 300)))
        w.add_message(cid, log_time=t, data=data, publish_time=t + 7,
                      sequence=None if numbered else seq[cid])
        seq[cid] += 1
        if n % 700 == 699:
            w.flush()
        if n == 1500:
            w.add_attachment(create_time=1, log_time=t, name="a.urdf", media_type="application/xml",
                             data=b"<robot/>")
    w.add_metadata("result", {"status": "completed"})
    w.finish()
    return out.getvalue()


@pytest.mark.parametrize("cls", WRITERS)
@pytest.mark.parametrize("compression", [CompressionType.ZSTD, CompressionType.NONE, CompressionType.LZ4])
@pytest.mark.parametrize("chunk_size", [1024, 64 * 1024])
def test_the_writers_write_the_bytes_of_mcaps_writer(cls, compression, chunk_size):
    plain = write(Writer, compression, chunk_size, seed=3)
    ours = write(cls, compression, chunk_size, seed=3)
    assert ours == plain
    messages = list(make_reader(io.BytesIO(ours)).iter_messages())
    assert len(messages) == 3000  # and mcap's reader reads it back, indexes and all
    # Sequence None: each channel's messages numbered 0, 1, 2, ... as the stream above numbers them.
    assert write(cls, compression, chunk_size, seed=3, numbered=True) == plain


@pytest.mark.parametrize("cls", WRITERS)
def test_channel_counts_are_the_messages_of_each_channel(cls):
    w = cls(io.BytesIO(), chunk_size=256)
    w.start()
    schema = w.register_schema("S", "jsonschema", b"{}")
    a, b, _ = (w.register_channel(f"/{n}", "json", schema) for n in "abc")
    for i in range(100):
        w.add_message(b if i % 3 else a, i, b"x" * i, i, None)
    assert w.channel_counts() == {b: 66, a: 34}
    w.finish()


def test_the_recorder_writes_with_the_compiled_writer_where_it_is_built():
    assert type(open_writer(io.BytesIO())) is (CompiledWriter if native.available() else LeanWriter)


def test_lean_writer_needs_chunks():
    with pytest.raises(ValueError, match="chunked"):
        LeanWriter(io.BytesIO(), use_chunking=False)
