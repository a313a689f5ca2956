"""/missions/{id}/events: the mission's events as Server-Sent Events."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Header, Query, Response
from fastapi.responses import StreamingResponse

from . import lifecycle, sse, views
from .context import Context, context
from .problems import ProblemError, responses
from .routes_missions import found
from .submission import FieldError

router = APIRouter(tags=["missions"])


@router.get(
    "/missions/{mission_id}/events", summary="Follow a mission (Server-Sent Events)",
    description="One SSE message per mission event, `id:` its sequence number, `data:` the "
                "MissionEvent JSON, from the first (or after `Last-Event-ID` / `?after=`) to the "
                "terminal event and, while a recorder is closing the mission's files, on to its "
                "`artifacts-ready` (at most 30 s after the end; not for a mission whose recording is "
                "`not-recorded`), then the stream ends. "
                "`?states=10` adds the latest RobotState up to 10 times a second as "
                "`event: state` (no id), each followed by the latest "
                "Clearance as `event: clearance` when the collision check sent a new one, and for a "
                "mission with a `coverage` the latest CoverageUpdate as `event: coverage` (its "
                "`within_spec_percent` and `sensor_samples` so far; ~2 a second). 204 "
                "when the mission has ended and the client has seen everything (EventSource then "
                "stops reconnecting).",
    responses={200: {"description": "The event stream",
                     "content": {"text/event-stream": {"schema": sse.SSE_EVENT}}},
               204: {"description": "The mission has ended and nothing is left to send"},
               **responses(401, 404, 422)},
    response_class=StreamingResponse,
)
def events(mission_id: str, ctx: Annotated[Context, Depends(context)],
           last_event_id: Annotated[str | None, Header(max_length=32)] = None,
           after: Annotated[int | None, Query(ge=0, le=2**31 - 1,
                                              description="as Last-Event-ID, for clients that cannot "
                                                          "set headers")] = None,
           states: Annotated[float, Query(ge=0, le=50, description="live states per second")] = 0.0):
    m = found(ctx, mission_id)
    try:
        seen = sse.parse_last_event_id(last_event_id)
    except ValueError:
        raise ProblemError(422, "validation", "Last-Event-ID: not an event id of this API (a number)",
                           title="Invalid request",
                           errors=[FieldError("Last-Event-ID", "not an event id of this API")]) from None
    start = max(x for x in (seen, after, 0) if x is not None)
    if m.status in lifecycle.TERMINAL and start >= m.last_seq:
        return Response(status_code=204)
    return StreamingResponse(
        sse.stream(ctx.store, ctx.hub, ctx.states, mission_id, start, states, ctx.follower.clearances,
                   files_due=lambda: bool(ctx.follower.alive.get("recorder"))
                   and "recording" not in ctx.store.artifacts(mission_id)
                   and views.recording_of(ctx.store, mission_id).state != "not-recorded",
                   coverage=ctx.follower.coverage),
        media_type="text/event-stream",
        headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})
