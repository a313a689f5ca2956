"""The listing of a recordings folder (services.recorder.catalog, `flyalong recordings`):
finished, cut and unreadable files."""

from __future__ import annotations

import shutil

from services.cli import main as flyalong
from services.recorder.catalog import listing, table
from services.recorder.reading import verify


def test_recordings_lists_finished_and_cut_files(recorded, tmp_path, capsys):
    spec, path, _ = recorded
    shutil.copy(path, tmp_path / "a.mcap")
    (tmp_path / "b.mcap").write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    (tmp_path / "c.mcap").write_text("not mcap")
    (tmp_path / "d.mcap").write_bytes(b"")
    entries = {e.path.name: e for e in listing(tmp_path)}
    assert entries["d.mcap"].state.startswith("unreadable")
    assert entries["a.mcap"].status == "completed" and entries["a.mcap"].state == "ok"
    assert entries["a.mcap"].mission_id == spec.id
    assert entries["a.mcap"].messages == verify(path)
    assert entries["b.mcap"].state == "truncated" and entries["b.mcap"].mission_id == spec.id
    assert entries["c.mcap"].state.startswith("unreadable")
    assert flyalong(["recordings", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "completed" in out and "[truncated]" in out and "a.mcap" in out
    assert len(table(list(entries.values()), tmp_path)) == 5
    assert flyalong(["recordings", str(tmp_path / "nowhere")]) == 2
    assert "flyalong: error: recordings:" in capsys.readouterr().err
