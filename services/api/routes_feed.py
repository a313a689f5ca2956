"""/events: every mission's changes as Server-Sent Events, for the dashboard's live table.

One message per change: `event: mission` with the MissionBrief as it is now (a new mission, a
new status, its summary or verdict arriving), `event: deleted` with `{"id": ...}`. The stream
has no ids and no replay: a client that (re)connects lists /missions again. Changes are found in
the database (`updated`), woken at once by this process and polled every second for the others.
"""

from __future__ import annotations

import asyncio
import json
import time
from collections.abc import AsyncIterator
from typing import Annotated

from fastapi import APIRouter, Depends
from fastapi.responses import StreamingResponse
from starlette.concurrency import run_in_threadpool

from . import views
from .context import Context, context
from .live import EventHub
from .problems import responses
from .sse import KEEPALIVE, POLL, RETRY_MS, SSE_EVENT, frame
from .store import UNAVAILABLE, Store, now

router = APIRouter(tags=["missions"])


async def feed(store: Store, hub: EventHub) -> AsyncIterator[bytes]:
    hub.clients += 1
    listener = hub.feed()
    try:
        yield f"retry: {RETRY_MS}\n\n".encode()
        since = now()
        sent: dict[str, object] = {}  # id -> the `updated` last sent (rows at `since` come again)
        next_keepalive = time.monotonic() + KEEPALIVE
        while True:
            woken = listener.take()
            rows = await run_in_threadpool(store.changed_since, since)
            for m in rows:
                if sent.get(m.id) != m.updated:
                    sent[m.id] = m.updated
                    yield frame(views.brief(m).model_dump_json(), event="mission")
                    next_keepalive = time.monotonic() + KEEPALIVE
            if rows:
                if rows[-1].updated > since:
                    since = rows[-1].updated
                    sent = {m.id: m.updated for m in rows if m.updated == since}
            for mission_id in woken - {m.id for m in rows}:
                if await run_in_threadpool(store.get, mission_id) is None:
                    sent.pop(mission_id, None)
                    yield frame(json.dumps({"id": mission_id}), event="deleted")
            if time.monotonic() >= next_keepalive:
                next_keepalive = time.monotonic() + KEEPALIVE
                yield b": keepalive\n\n"
            try:  # woken by this process's changes; the others' are seen by polling
                await asyncio.wait_for(listener.wake.wait(), timeout=POLL)
            except TimeoutError:
                pass
    except UNAVAILABLE:
        return  # the database is down: the client reconnects (retry:) and gets the table anew
    finally:
        hub.release_feed(listener)
        hub.clients -= 1


@router.get(
    "/events", summary="Every mission's changes (Server-Sent Events)",
    description="`event: mission` with the MissionBrief each time a mission is submitted, moves "
                "on, gets its summary or verdict; `event: deleted` with `{\"id\": ...}`. No ids, "
                "no replay: after (re)connecting, list /missions again. For live tables.",
    responses={200: {"description": "The change stream",
                     "content": {"text/event-stream": {"schema": SSE_EVENT}}},
               **responses(401)},
    response_class=StreamingResponse,
)
def events(ctx: Annotated[Context, Depends(context)]) -> StreamingResponse:
    return StreamingResponse(feed(ctx.store, ctx.hub), media_type="text/event-stream",
                             headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})
