"""Recording missions: the append-mode CSV text log (and, later, MCAP per mission)."""

from .textlog import TextLog, csv_header, csv_row

__all__ = ["TextLog", "csv_header", "csv_row"]
