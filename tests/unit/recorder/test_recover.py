"""Crash safety on disk and recover (services.recorder.recover): what a kill leaves after a
flush, a valid prefix from a file cut anywhere or with a damaged chunk, and `flyalong recover`
in place keeping the original."""

from __future__ import annotations

import json
import shutil
import struct

import pytest
from mcap.opcode import Opcode
from mcap.stream_reader import CRCValidationError
from zstandard import ZstdError

from services.cli import main as flyalong
from services.recorder import (
    Recording,
)
from services.recorder.reading import NotARecording, verify
from services.recorder.recover import recover
from tests.support.recorder import (
    Clock,
    bus_messages,
    state_json,
    write_states,
)


def test_what_is_on_disk_after_a_flush_survives_a_kill(tmp_path):
    """The file as the OS has it (what a kill -9 leaves) holds every message written before
    the last flush, and `write` flushes on its own once `flush_interval` has passed."""
    clock = Clock()
    rec = Recording(tmp_path / "m.mcap", "m", flush_interval=0.2, clock=clock)
    write_states(rec, range(300))
    rec.flush()
    write_states(rec, range(300, 310))
    snapshot = tmp_path / "killed.mcap"
    shutil.copy(rec.path, snapshot)
    saved = recover(snapshot, tmp_path / "saved.mcap")
    states = [m for m in bus_messages(tmp_path / "saved.mcap") if m.topic.endswith("/state")]
    assert [m.data for m in states[:300]] == [state_json("m", i, i / 100) for i in range(300)]
    assert len(states) < 310 and not saved.was_complete
    clock.now = 0.19
    rec.write("state", state_json("m", 310, 3.1))  # not yet flush_interval after the flush
    shutil.copy(rec.path, snapshot)
    recover(snapshot, tmp_path / "saved.mcap")
    assert len([m for m in bus_messages(tmp_path / "saved.mcap") if m.topic.endswith("/state")]) < 311
    clock.now = 0.2
    rec.write("state", state_json("m", 311, 3.11))  # flush_interval after the flush: flushed
    shutil.copy(rec.path, snapshot)
    recover(snapshot, tmp_path / "saved.mcap")
    assert [m.data for m in bus_messages(tmp_path / "saved.mcap") if m.topic.endswith("/state")] \
        == [state_json("m", i, i / 100) for i in range(311)] + [state_json("m", 311, 3.11)]
    rec.close()


def test_recover_at_every_cut_gives_a_valid_prefix(tmp_path):
    rec = Recording(tmp_path / "full.mcap", "m", chunk_size=4096)
    for first in range(0, 200, 40):
        write_states(rec, range(first, first + 40))
        rec.flush()
    rec.close()
    original = [m.data for m in bus_messages(tmp_path / "full.mcap")]
    raw = (tmp_path / "full.mcap").read_bytes()
    counts = []
    for cut in range(0, len(raw), max(1, len(raw) // 97)):
        (tmp_path / "cut.mcap").write_bytes(raw[:cut])
        if cut < 8:
            with pytest.raises(NotARecording):
                recover(tmp_path / "cut.mcap", tmp_path / "out.mcap")
            continue
        result = recover(tmp_path / "cut.mcap", tmp_path / "out.mcap")
        got = [m.data for m in bus_messages(tmp_path / "out.mcap")]
        assert got == original[: len(got)]
        assert verify(tmp_path / "out.mcap") == result.messages
        counts.append(len(got))
    assert counts == sorted(counts) and counts[-1] == 200 and 0 in counts


def test_recover_skips_a_damaged_chunk_and_keeps_the_rest(tmp_path):
    rec = Recording(tmp_path / "m.mcap", "m", chunk_size=2048)
    write_states(rec, range(100))
    rec.close()
    raw = bytearray((tmp_path / "m.mcap").read_bytes())
    chunks, pos = [], 8
    while pos + 9 <= len(raw):
        opcode, length = struct.unpack_from("<BQ", raw, pos)
        if opcode == Opcode.CHUNK:
            chunks.append((pos, length))
        pos += 9 + length
    start, length = chunks[len(chunks) // 2]
    raw[start + 9 + length - 10] ^= 0xFF  # inside the compressed records of a middle chunk
    (tmp_path / "bad.mcap").write_bytes(bytes(raw))
    with pytest.raises((CRCValidationError, ZstdError)):
        verify(tmp_path / "bad.mcap")
    result = recover(tmp_path / "bad.mcap", tmp_path / "out.mcap")
    assert len(result.damaged) == 1 and "CHUNK" in result.damaged[0]
    seqs = [json.loads(m.data)["seq"] for m in bus_messages(tmp_path / "out.mcap")]
    assert 50 < len(seqs) < 100 and seqs == sorted(seqs) and seqs[0] == 0 and seqs[-1] == 99


def test_cli_recover_in_place_keeps_the_original(recorded, tmp_path, capsys):
    _, path, _ = recorded
    raw = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(raw[: len(raw) * 2 // 3])
    assert flyalong(["recover", str(cut)]) == 0
    out = capsys.readouterr().out
    n = int(out.split("recovered ")[1].split()[0])
    assert 0 < n == verify(cut)
    assert (tmp_path / "cut.mcap.damaged").read_bytes() == raw[: len(raw) * 2 // 3]
    assert flyalong(["recover", str(cut)]) == 0
    assert "nothing to recover" in capsys.readouterr().out
    assert flyalong(["recover", str(tmp_path / "missing.mcap")]) == 2
    (tmp_path / "x.mcap").write_text("hello")
    assert flyalong(["recover", str(tmp_path / "x.mcap"), "-o", str(tmp_path / "y.mcap")]) == 2
    assert "not an MCAP file" in capsys.readouterr().err
