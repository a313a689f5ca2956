"""`flyalong recover`: a recording cut short (its writer killed, the disk full) rewritten into
a valid MCAP file with everything that was whole in it.

Schemas, channels, messages (same log and publish times, same sequence numbers, in file
order), attachments and metadata are copied; a `flyalong.recovered` metadata record says from
what; when the mission's own `flyalong.result` record is missing (it is written at the end) it
is derived from the messages that were saved.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

import pydantic_core
from mcap.writer import CompressionType, Writer

from .clock import Outcome
from .reading import Scan, mission_key, scan
from .recording import CHUNK_SIZE, LIBRARY


@dataclass
class Recovered:
    source: Path
    output: Path
    messages: int
    channels: int
    attachments: int
    was_complete: bool  # the source had its footer already
    truncated_bytes: int  # bytes at the end that were no complete record
    damaged: list[str]

    def describe(self) -> str:
        lost = (f"; {self.truncated_bytes} bytes at the end were an incomplete record"
                if self.truncated_bytes else "")
        bad = f"; {len(self.damaged)} damaged records skipped" if self.damaged else ""
        return (f"recovered {self.messages} messages ({self.channels} channels, "
                f"{self.attachments} attachments) from {self.source} into {self.output}{lost}{bad}")


def recover(source: str | Path, output: str | Path) -> Recovered:
    """Rewrite `source` into `output` (a different path). Raises NotARecording for a file that
    is not MCAP at all, OSError when either file cannot be used."""
    source, output = Path(source), Path(output)
    if source.resolve() == output.resolve():
        raise ValueError("recover writes a new file: give an output path other than the source")
    info = Scan()
    outcome = Outcome()
    tmp = output.with_name(output.name + ".partial")
    try:
        with open(tmp, "wb") as out:
            w = Writer(out, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD,
                       enable_data_crcs=True)
            w.start(profile="", library=f"{LIBRARY} (recovered)")
            schema_ids: dict[int, int] = {}
            channel_ids: dict[int, int] = {}

            def channel(cid: int) -> int:
                if cid not in channel_ids:
                    ch = info.channels[cid]
                    sid = 0
                    if ch.schema_id in info.schemas:
                        if ch.schema_id not in schema_ids:
                            s = info.schemas[ch.schema_id]
                            schema_ids[ch.schema_id] = w.register_schema(s.name, s.encoding, s.data)
                        sid = schema_ids[ch.schema_id]
                    channel_ids[cid] = w.register_channel(ch.topic, ch.message_encoding, sid,
                                                          dict(ch.metadata))
                return channel_ids[cid]

            count = 0
            for m in scan(source, info):
                w.add_message(channel(m.channel_id), log_time=m.log_time, data=m.data,
                              publish_time=m.publish_time, sequence=m.sequence)
                count += 1
                key = mission_key(m.topic)
                if key is not None:
                    try:
                        doc = pydantic_core.from_json(m.data)
                    except ValueError:
                        doc = None
                    outcome.see(key[1], doc if isinstance(doc, dict) else None)
            for cid in sorted(info.channels):  # channels that carried nothing are the layout too
                channel(cid)
            for a in info.attachments:
                w.add_attachment(create_time=a.create_time, log_time=a.log_time, name=a.name,
                                 media_type=a.media_type, data=a.data)
            names = set()
            for md in info.metadata:
                names.add(md.name)
                w.add_metadata(md.name, dict(md.metadata))
            if "flyalong.result" not in names:
                w.add_metadata("flyalong.result", {**outcome.metadata(), "messages": str(count),
                    "mission_messages": str(sum(outcome.counts.values())), "finished": ""})
            w.add_metadata("flyalong.recovered", {
                "source": str(source), "messages": str(count), "complete": str(info.footer).lower(),
                "truncated_bytes": str(info.truncated_bytes), "damaged": str(len(info.damaged)),
                "recovered_at": f"{time.time():.6f}"})
            w.finish()
            out.flush()
            os.fsync(out.fileno())
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, output)
    return Recovered(source, output, count, len(channel_ids), len(info.attachments), info.footer,
                     info.truncated_bytes, info.damaged)
