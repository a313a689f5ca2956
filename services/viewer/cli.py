"""`flyalong view FILE`: open a recording in the viewer (no bus needed)."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path

from services.signals import stop_on_signals


def register(subparsers: argparse._SubParsersAction) -> None:
    s = subparsers.add_parser("view", help="open an MCAP recording in the 3D viewer")
    s.add_argument("file", help="a mission recording (.mcap)")
    s.add_argument("--port", type=int, help="port (default FLYALONG_VIEWER_PORT or 8080)")
    s.add_argument("--host", help="host to listen on (default FLYALONG_VIEWER_HOST or 127.0.0.1)")
    s.set_defaults(func=_view)


def _view(args: argparse.Namespace) -> int:
    from .app import PortInUse, ViewerApp
    from .config import ViewerConfigError, load_viewer_config
    from .model import ViewerModel
    from .recording import RecordingError, read_messages

    path = Path(args.file)
    try:
        config = load_viewer_config()
        with path.open("rb") as f:  # fail here, before a server starts, on a bad file
            next(read_messages(f), None)
    except (OSError, RecordingError, ViewerConfigError) as err:
        print(f"flyalong: error: view: {path}: {err}", file=sys.stderr)
        return 2
    stop = threading.Event()
    stop_on_signals(stop, (signal.SIGTERM,))
    model = ViewerModel()
    try:
        app = ViewerApp(model, args.host or config.host, args.port if args.port is not None else config.port)
    except PortInUse as err:
        print(f"flyalong: error: view: {err}", file=sys.stderr)
        return 1
    try:
        views = app.open_recording(path)
        if not views:
            print(f"flyalong: error: view: {path}: no Flyalong mission in this file", file=sys.stderr)
            return 2
        app.start()
        print(f"viewer: {app.url}  ({', '.join(views)}; Ctrl-C stops)", flush=True)
        stop.wait()
    except KeyboardInterrupt:
        pass
    finally:
        app.close()
    return 0
