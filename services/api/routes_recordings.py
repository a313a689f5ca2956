"""/recordings: what the recorder has written (in FLYALONG_RECORDINGS), a file by name (HTTP
Range), and "play in the viewer" (playback.py)."""

from __future__ import annotations

import datetime as dt
import re
from pathlib import Path
from typing import Annotated

from fastapi import APIRouter, Depends, Request
from fastapi.responses import FileResponse
from pydantic import BaseModel
from starlette.concurrency import run_in_threadpool

from services.recorder.catalog import Entry, describe

from . import artifacts
from .context import Context, context
from .playback import Playback, PlaybackError
from .problems import ProblemError, responses
from .routes_artifacts import whole

router = APIRouter(tags=["recordings"])
NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,200}\.mcap$")


class RecordingInfo(BaseModel):
    name: str  # the file's name in the recorder's folder
    mission_id: str
    mission: str | None = None  # the mission's URL, if the API knows it
    started: dt.datetime | None = None  # first message
    duration: float  # s between the first and the last message
    messages: int
    size: int  # bytes
    status: str  # completed / failed / cancelled / unfinished
    verdict: str
    reason: str = ""
    state: str  # ok, truncated (still being written, or cut short), unreadable: ...
    download: str
    play: str  # POST here to play it in the viewer


class RecordingList(BaseModel):
    folder: str
    items: list[RecordingInfo]  # newest first


class PlaybackInfo(BaseModel):
    url: str  # the playback viewer
    recording: str
    missions: list[str]


def _file(ctx: Context, name: str) -> Path:
    if not NAME.match(name):
        raise ProblemError(404, "no-recording", f"no recording named {name!r}", title="Recording not found")
    path = ctx.config.recordings / name
    try:
        path = artifacts.inside(ctx.config.recordings, path)
    except LookupError:
        path = None
    if path is None or not path.is_file():
        raise ProblemError(404, "no-recording", f"no recording named {name!r} in {ctx.config.recordings}",
                           title="Recording not found")
    return path


def _info(e: Entry, known: bool) -> RecordingInfo:
    name = e.path.name
    return RecordingInfo(
        name=name, mission_id=e.mission_id, mission=f"/missions/{e.mission_id}" if known else None,
        started=dt.datetime.fromtimestamp(e.start_ns / 1e9, dt.UTC) if e.start_ns else None,
        duration=e.duration, messages=e.messages, size=e.size, status=e.status, verdict=e.verdict,
        reason=e.reason, state=e.state, download=f"/recordings/{name}", play=f"/recordings/{name}/play")


def _listing(ctx: Context) -> RecordingList:
    root = ctx.config.recordings
    files = sorted((p for p in root.glob("*.mcap") if p.is_file() and NAME.match(p.name)),
                   key=lambda p: p.stat().st_mtime, reverse=True) if root.is_dir() else []
    entries = [describe(p) for p in files]
    known = {e.mission_id for e in entries if ctx.store.get(e.mission_id) is not None}
    return RecordingList(folder=str(root), items=[_info(e, e.mission_id in known) for e in entries])


@router.get("/recordings", response_model=RecordingList, summary="The recorder's files",
            description="Every .mcap file in FLYALONG_RECORDINGS, newest first: its mission, "
                        "outcome, size, whether it is finished.", responses=responses(401))
async def list_recordings(ctx: Annotated[Context, Depends(context)]) -> RecordingList:
    return await run_in_threadpool(_listing, ctx)


@router.api_route("/recordings/{name}", methods=["GET", "HEAD"], summary="A recording file",
                  response_class=FileResponse,
                  responses={200: {"content": {"application/x-mcap": {"schema": {"type": "string",
                                                                                  "format": "binary"}}},
                                   "description": "The recording"},
                             206: {"description": "Part of it (Range)"},
                             416: {"description": "Range Not Satisfiable"},
                             **responses(401, 404, 409)})
def recording_file(name: str, ctx: Annotated[Context, Depends(context)]) -> FileResponse:
    path = _file(ctx, name)
    return whole(path, path, artifacts.MEDIA["recording"], "recording")


def playback(request: Request) -> Playback:
    app = request.app
    if getattr(app.state, "playback", None) is None:
        app.state.playback = Playback()
    return app.state.playback


@router.post("/recordings/{name}/play", response_model=PlaybackInfo,
             summary="Play a recording in the viewer",
             description="Loads it into the API's playback viewer (a viser viewer of its own, "
                         "started on first use; FLYALONG_PLAYBACK_PORT) and returns its URL: the "
                         "recording plays from its start, with Play / Pause, speed and the time "
                         "slider. One recording at a time: the next request replaces it.",
             responses=responses(401, 404, 503))
def play(name: str, ctx: Annotated[Context, Depends(context)],
         player: Annotated[Playback, Depends(playback)]) -> PlaybackInfo:
    path = _file(ctx, name)
    try:
        now = player.play(path)
    except PlaybackError as err:
        raise ProblemError(503, "playback-unavailable", str(err), title="Playback unavailable") from None
    return PlaybackInfo(url=now.url, recording=now.recording, missions=now.missions)


@router.get("/playback", response_model=PlaybackInfo | None, summary="What the playback viewer shows",
            description="null until a recording has been played.", responses=responses(401))
def playing(player: Annotated[Playback, Depends(playback)]) -> PlaybackInfo | None:
    if player.now is None:
        return None
    return PlaybackInfo(url=player.now.url, recording=player.now.recording, missions=player.now.missions)
