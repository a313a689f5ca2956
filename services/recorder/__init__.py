"""Recording missions: one MCAP file per mission (every mission key a channel, plus Foxglove
channels), the append-mode CSV text log, recovery of cut-off files, replay onto the bus.

Layout and conventions: docs/recording.md.
"""

from .recording import Recording, RecordingError, open_recording
from .textlog import TextLog, csv_header, csv_row

__all__ = ["Recording", "RecordingError", "TextLog", "csv_header", "csv_row",
           "open_recording"]
