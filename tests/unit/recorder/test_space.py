"""The recorder's probe of its directory (services.recorder.space): whether it can write
there, and if not why, without leaving anything behind."""

from __future__ import annotations

import pytest

from services.recorder.space import PROBE_BYTES, probe
from tests.support.system import small_disk_at


def test_a_writable_directory_is_made_if_missing_and_left_as_it_was(tmp_path):
    where = tmp_path / "a" / "b"
    assert probe(where) is None
    assert where.is_dir() and list(where.iterdir()) == []


def test_a_file_in_place_of_the_directory_is_said(tmp_path):
    (tmp_path / "recordings").write_text("not a directory")
    why = probe(tmp_path / "recordings")
    assert why is not None and str(tmp_path / "recordings") in why and "File exists" in why
    why = probe(tmp_path / "recordings" / "deeper")
    assert why is not None and "Not a directory" in why


@pytest.mark.system  # mounts a small tmpfs (`mount`, a process)
def test_a_full_disk_is_said_and_freed_space_is_seen(tmp_path):
    with small_disk_at(tmp_path / "small", "256k") as where:
        filler = where / "filler"
        with open(filler, "wb") as f:
            try:
                while True:
                    f.write(bytes(PROBE_BYTES // 4))
                    f.flush()
            except OSError:
                pass
        why = probe(where)
        assert why is not None and "No space left on device" in why
        assert sorted(p.name for p in where.iterdir()) == ["filler"]  # the probe is not left
        filler.unlink()
        assert probe(where) is None
