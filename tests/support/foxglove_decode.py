"""Decoding the recordings' Foxglove channels in tests: protobuf, with the schema the channel
carries (mcap-protobuf-support builds the message classes from its descriptor)."""

from __future__ import annotations

from functools import cache

from mcap.records import Schema
from mcap_protobuf.decoder import DecoderFactory

from services.recorder.schemas import foxglove_schema

_FACTORY = DecoderFactory()


@cache
def _decoder(name: str, encoding: str, data: bytes):
    # The factory caches its decoders by schema id: one id per distinct schema.
    schema_id = _decoder.cache_info().currsize + 1
    decoder = _FACTORY.decoder_for("protobuf", Schema(id=schema_id, name=name, encoding=encoding,
                                                      data=data))
    assert decoder is not None, name
    return decoder


def decode(schema, data: bytes):
    """A message of a channel whose schema is `schema` (an MCAP Schema record, or a
    foxglove-sdk message class) as a protobuf message."""
    if isinstance(schema, type):
        name, encoding, raw = foxglove_schema(schema)
    else:
        name, encoding, raw = schema.name, schema.encoding, bytes(schema.data)
    return _decoder(name, encoding, raw)(data)


def foxglove_messages(messages, info, topic: str) -> list:
    """(log time, decoded message) of every message of `topic` in a read_all() result."""
    out = []
    for m in messages:
        ch = info.channels[m.channel_id]
        if ch.topic == topic:
            out.append((m.log_time, decode(info.schemas[ch.schema_id], m.data)))
    return out


def without_stamps(message) -> dict:
    """A decoded message as a dict without its `timestamp` fields (wall-clock dependent)."""
    from google.protobuf.json_format import MessageToDict

    def strip(value):
        if isinstance(value, dict):
            return {k: strip(v) for k, v in value.items() if k != "timestamp"}
        if isinstance(value, list):
            return [strip(v) for v in value]
        return value

    return strip(MessageToDict(message, preserving_proto_field_name=True))
