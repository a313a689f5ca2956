"""A small Server-Sent Events reader over httpx, as a dashboard's EventSource reads them."""

from __future__ import annotations

import json
from dataclasses import dataclass

import httpx


@dataclass
class Message:
    id: str | None
    event: str
    data: str

    def json(self):
        return json.loads(self.data)


def read(response: httpx.Response, limit: int | None = None):
    """Yield the messages of an open streaming response (until it ends, or `limit` of them)."""
    fields: dict[str, str] = {}
    data: list[str] = []
    n = 0
    for line in response.iter_lines():
        if line == "":
            if data:
                yield Message(fields.get("id"), fields.get("event", "message"), "\n".join(data))
                n += 1
                if limit is not None and n >= limit:
                    return
            fields, data = {}, []
            continue
        if line.startswith(":"):
            continue
        name, _, value = line.partition(":")
        value = value.removeprefix(" ")
        if name == "data":
            data.append(value)
        else:
            fields[name] = value


def collect(client: httpx.Client, path: str, last_event_id: int | None = None,
            limit: int | None = None, timeout: float = 60.0, **params) -> tuple[int, list[Message]]:
    headers = {"Last-Event-ID": str(last_event_id)} if last_event_id is not None else {}
    with client.stream("GET", path, headers=headers, params=params,
                       timeout=httpx.Timeout(timeout, read=timeout)) as r:
        if r.status_code != 200:
            return r.status_code, []
        return 200, list(read(r, limit))
