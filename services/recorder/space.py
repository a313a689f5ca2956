"""Whether the recorder can write where it records: a probe of its directory, made if missing
(as a recording makes it), a small file written there and removed. A recorder that cannot
write takes no missions (services.recorder.service; docs/decisions/0044-recorder-hands-over.md).
"""

from __future__ import annotations

import os
from pathlib import Path

# bytes the probe writes: a file system that cannot hold this cannot hold a recording's first
# chunk either (tmpfs and ext4 refuse it at write(), not later).
PROBE_BYTES = 64 * 1024


def probe(directory: Path) -> str | None:
    """Why nothing can be written in `directory` now (None: it can), naming the directory."""
    path = directory / f".flyalong-probe-{os.getpid()}"
    try:
        directory.mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        try:
            left = memoryview(bytes(PROBE_BYTES))
            while left:
                left = left[os.write(fd, left):]
        finally:
            os.close(fd)
    except OSError as err:
        return f"cannot write in {directory}: {err.strerror or err}" + (
            f" (errno {err.errno})" if err.errno else "")
    finally:
        try:
            path.unlink()
        except OSError:
            pass
    return None
