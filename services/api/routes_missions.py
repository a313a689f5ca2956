"""/missions: submit, list, read, cancel, delete."""

from __future__ import annotations

import asyncio
import logging
from pathlib import Path
from typing import Annotated, Literal

from fastapi import APIRouter, Depends, Header, Query, Request, Response
from fastapi.responses import JSONResponse
from starlette.concurrency import run_in_threadpool

from services.messages import MissionSpec

from . import catalog, lifecycle, views
from .context import Context, context
from .links import MISSION_LINKS
from .problems import ProblemError, from_submission, responses
from .resources import Mission, MissionPage
from .store import BadCursor, Busy, IdConflict, IdempotencyMismatch
from .submission import (
    FieldError,
    SubmissionError,
    check_robot,
    check_work,
    needs_robot,
    read_body,
    resolve,
)

log = logging.getLogger("flyalong.api")
router = APIRouter(tags=["missions"])
StatusName = Literal["submitted", "accepted", "queued", "planned", "running", "completed", "failed",
                     "cancelled"]
VerdictName = Literal["safe", "clearance-violated", "collision", "unchecked"]

SUBMISSION_SCHEMA = {"oneOf": [{"$ref": "#/components/schemas/MissionSpec"},
                               {"$ref": "#/components/schemas/PresetSubmission"}]}


def found(ctx: Context, mission_id: str):
    m = ctx.store.get(mission_id)
    if m is None:
        raise ProblemError(404, "not-found", f"no mission {mission_id!r}", title="Mission not found")
    return m


def _resource_response(ctx: Context, m, status: int, headers: dict[str, str] | None = None,
                       fresh: MissionSpec | None = None) -> JSONResponse:
    """`fresh`: the spec of a mission just admitted (views.mission)."""
    body = views.mission(ctx.store, m, fresh).model_dump_json()
    return Response(body, status_code=status, media_type="application/json",  # type: ignore[return-value]
                    headers={"Location": f"/missions/{m.id}", **(headers or {})})


@router.post(
    "/missions", status_code=202, response_model=Mission,
    summary="Submit a mission",
    description="A MissionSpec (JSON, or YAML with `Content-Type: application/yaml`; `id` may be "
                "left out: one is made), or `{\"preset\": NAME, \"overrides\": {...}}`. The "
                "mission is stored before the answer (202, `Location: /missions/{id}`), then its "
                "spec goes on the bus. The same submission again returns the same mission (200): "
                "by `Idempotency-Key`, or by an identical spec with the same id.",
    responses={202: {"links": MISSION_LINKS},
               200: {"model": Mission, "description": "The same submission as before: its mission",
                     "links": MISSION_LINKS},
               **responses(400, 401, 409, 413, 415, 422, 429)},
    openapi_extra={"requestBody": {"required": True, "content": {
        "application/json": {"schema": SUBMISSION_SCHEMA},
        "application/yaml": {"schema": SUBMISSION_SCHEMA}}}},
)
async def submit(request: Request, ctx: Annotated[Context, Depends(context)],
                 idempotency_key: Annotated[str | None, Header(max_length=255)] = None):
    raw = await request.body()
    try:
        submission = resolve(read_body(raw, request.headers.get("content-type")),
                             catalog.preset_document)
        check_work(submission.spec, ctx.config.limits)
        if needs_robot(submission.spec):
            await run_in_threadpool(check_robot, submission.spec)  # a robot's first load: ~50 ms
        else:
            check_robot(submission.spec)  # the trajectory's order alone: no model to load
    except SubmissionError as err:
        raise from_submission(err) from None
    spec = submission.spec
    try:
        # Committed with whatever else queued meanwhile (group commit), answered once stored.
        admission = await asyncio.wrap_future(ctx.store.admit_later(
            spec, submission.request_hash, idempotency_key, ctx.config.max_waiting))
    except IdempotencyMismatch as err:
        raise ProblemError(422, "idempotency-key-reused",
                           f"this Idempotency-Key was used for another request (mission "
                           f"{err.mission_id!r}): a new request needs a new key",
                           title="Idempotency-Key reused") from None
    except IdConflict:
        raise ProblemError(409, "id-conflict", f"mission id {spec.id!r} is taken by another spec: "
                           "choose another id, or leave it out to get one",
                           title="Mission id taken") from None
    except Busy as err:
        raise ProblemError(429, "too-many-missions",
                           f"{err.waiting} missions are waiting to fly already (at most "
                           f"{ctx.config.max_waiting}, FLYALONG_API_MAX_WAITING): try again later",
                           title="Too many missions",
                           headers={"Retry-After": str(ctx.config.retry_after)}) from None
    if admission.created:
        ctx.hub.notify(spec.id)  # the dashboard's feed lists it at once
        try:
            await run_in_threadpool(ctx.follower.publish_spec, spec, spec.id)
        except Exception as err:  # noqa: BLE001 - stored: the follower sends it again
            log.warning("%s: publishing the spec failed (%r); it is sent again", spec.id, err)
    if admission.created:  # as stored: nothing can have happened to it yet worth a query
        return _resource_response(ctx, admission.mission, 202, None, fresh=spec)
    m = await run_in_threadpool(ctx.store.get, admission.mission.id)
    if m is None:  # deleted in between
        raise ProblemError(409, "id-conflict", f"mission {admission.mission.id!r} was deleted meanwhile")
    return await run_in_threadpool(_resource_response, ctx, m, 200, {"Idempotent-Replayed": "true"})


@router.get("/missions", response_model=MissionPage, summary="List missions, newest first",
            responses=responses(401, 422))
def list_missions(request: Request, ctx: Annotated[Context, Depends(context)],
                  status: StatusName | None = None, verdict: VerdictName | None = None,
                  robot: Annotated[str | None, Query(max_length=255)] = None,
                  limit: Annotated[int, Query(ge=1, le=500)] = 50,
                  cursor: Annotated[str | None, Query(max_length=512)] = None,
                  q: Annotated[str | None, Query(max_length=63, description="part of the mission id")]
                  = None) -> MissionPage:
    try:
        rows, next_cursor = ctx.store.page(limit, cursor, status, verdict, robot, q)
    except BadCursor as err:
        raise ProblemError(422, "validation", f"cursor: {err}", title="Invalid request",
                           errors=[FieldError("cursor", str(err))]) from None
    nxt = None
    if next_cursor is not None:
        nxt = f"/missions?{request.url.include_query_params(cursor=next_cursor).query}"
    return MissionPage(items=[views.brief(m) for m in rows], next_cursor=next_cursor, next=nxt)


@router.get("/missions/{mission_id}", response_model=Mission, summary="One mission",
            responses=responses(401, 404))
def get_mission(mission_id: str, ctx: Annotated[Context, Depends(context)]) -> Mission:
    return views.mission(ctx.store, found(ctx, mission_id))


@router.post("/missions/{mission_id}/cancel", status_code=202, response_model=Mission,
             summary="Cancel a mission",
             description="Asks the system to stop the mission (a cancel request on the bus): a "
                         "flying one stops within 0.5 s, one not yet flying as soon as its plan "
                         "reaches the kinematics; it ends `cancelled`. 202 while that happens; 200 "
                         "if it is cancelled already; 409 if it ended otherwise.",
             responses={200: {"model": Mission, "description": "Cancelled already"},
                        **responses(401, 404, 409)})
def cancel(mission_id: str, ctx: Annotated[Context, Depends(context)]):
    m = found(ctx, mission_id)
    if m.status == "cancelled":
        return _resource_response(ctx, m, 200)
    if m.status in lifecycle.TERMINAL:
        raise ProblemError(409, "mission-ended", f"mission {mission_id!r} has ended already: {m.status}",
                           title="Mission ended")
    m = ctx.store.request_cancel(mission_id) or m
    ctx.hub.notify(mission_id)
    ctx.follower.publish_cancel(mission_id, "cancel requested through the API")
    if m.status == "submitted" and not m.acknowledged:
        # No planner has it: nobody else could end it.
        ctx.follower.end(mission_id, "cancelled", "cancelled",
                         "cancelled through the API before any service took it")
    return _resource_response(ctx, found(ctx, mission_id), 202)


@router.delete("/missions/{mission_id}", status_code=204, summary="Delete a finished mission",
               description="Removes the mission, its events and its files (recording, text log, "
                           "plots). A mission that has not ended cannot be deleted: cancel it first.",
               responses=responses(401, 404, 409))
def delete_mission(mission_id: str, ctx: Annotated[Context, Depends(context)]) -> Response:
    from .artifacts import find_recording, inside, text_log_of

    m = found(ctx, mission_id)
    if m.status not in lifecycle.TERMINAL:
        raise ProblemError(409, "mission-active", f"mission {mission_id!r} is {m.status}: cancel it "
                           "first, then delete it", title="Mission not finished")
    files = [Path(p) for p in ctx.store.delete(mission_id)]
    ctx.hub.notify(mission_id)  # the feed says it is gone
    recording = find_recording(ctx.config.recordings, mission_id, m.created)
    if recording is not None:
        files += [recording, text_log_of(recording)]
    for f in files:
        for root in (ctx.config.recordings, ctx.config.plots_dir):
            try:
                inside(root, f).unlink(missing_ok=True)
                break
            except (LookupError, OSError):
                continue
    plots = ctx.config.plots_dir / mission_id
    if plots.is_dir():
        for p in plots.glob("*.png"):
            p.unlink(missing_ok=True)
        plots.rmdir()
    return Response(status_code=204)
