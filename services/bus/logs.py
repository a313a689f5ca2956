"""The one log layout of every process: standard `logging`, configured once a process, one
line a record on stderr: `[service/instance] mission: text` for a service's own lines
(services.bus.service.Service.log), `[service] text` for the others (the API's modules,
`flyalong up`)."""

from __future__ import annotations

import functools
import logging
import sys


class _Lines(logging.Formatter):
    """`[service/instance] mission: text`: the service is the logger's name under `flyalong.`
    (`flyalong.api`, `flyalong.recorder`); a service's own lines (Service.log) carry its
    instance and, when they are about one, the mission. The one layout every process writes."""

    def format(self, record: logging.LogRecord) -> str:
        who = record.name.removeprefix("flyalong.")
        instance = getattr(record, "instance", None)
        mission = getattr(record, "mission", None)
        head = f"[{who}/{instance}]" if instance else f"[{who}]"
        return f"{head} {mission}: {record.getMessage()}" if mission else f"{head} {record.getMessage()}"


class _Stderr(logging.StreamHandler):
    """To whatever sys.stderr is when a line is written (a test's capture, a redirect)."""

    def emit(self, record: logging.LogRecord) -> None:
        self.stream = sys.stderr
        super().emit(record)

    def handleError(self, record: logging.LogRecord) -> None:
        pass  # stderr is gone (a killed `flyalong up` read it): shut down cleanly anyway


@functools.cache
def configure_logging() -> logging.Logger:
    """Standard logging for every `flyalong.*` logger, set up once a process: to stderr, one
    line a record, at INFO. Called on import: a service's module and the API's get it alike."""
    root = logging.getLogger("flyalong")
    handler = _Stderr(sys.stderr)
    handler.setFormatter(_Lines())
    root.addHandler(handler)
    root.setLevel(logging.INFO)
    root.propagate = False
    return root


def log(service: str, text: str) -> None:
    """One line of `service`'s log (logger `flyalong.<service>`)."""
    logging.getLogger(f"flyalong.{service}").info(text)


configure_logging()
