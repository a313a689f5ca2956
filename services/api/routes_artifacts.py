"""A mission's files: recording (MCAP, with Range), text log, summary, plots."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from fastapi import APIRouter, Depends
from fastapi.responses import FileResponse

from services.messages import MissionSummary

from . import artifacts, lifecycle, views
from .context import Context, context
from .problems import ProblemError, responses
from .routes_missions import found

router = APIRouter(tags=["artifacts"])
PlotName = Literal["joints", "base_drift", "tracking", "path", "clearance", "coverage"]


def _recording(ctx: Context, mission_id: str) -> Path:
    """The mission's recording, wherever it is (404 if none); noted among its artifacts once
    the recorder has closed it."""
    m = found(ctx, mission_id)
    known = ctx.store.artifacts(mission_id).get("recording")
    path = None
    if known is not None and Path(known.path).is_file():
        path = artifacts.inside(ctx.config.recordings, Path(known.path))
    if path is None:
        path = artifacts.find_recording(ctx.config.recordings, mission_id, m.created)
    if path is None or not artifacts.finished(path):
        state = views.recording_of(ctx.store, mission_id)
        if state.state == "not-recorded":  # a file cut short by it would be 409 for ever
            raise ProblemError(404, "not-recorded", f"mission {mission_id!r} was not recorded: "
                               f"{state.reason}", title="Mission not recorded")
    if path is None:
        raise ProblemError(404, "no-recording",
                           f"no recording of mission {mission_id!r} in {ctx.config.recordings} "
                           "(is a recorder service running, and writing there?)",
                           title="Recording not found")
    if artifacts.finished(path):
        ctx.store.set_artifact(mission_id, "recording", str(path), artifacts.MEDIA["recording"],
                               path.stat().st_size)
    return path


def whole(path: Path, recording: Path, media_type: str, what: str) -> FileResponse:
    """`path` served whole, once `recording` is closed (the text log is complete then too:
    the recorder flushes it before it writes the recording's footer); until then 409 with
    Retry-After, never a file that is still being written."""
    if not artifacts.finished(recording):
        raise ProblemError(409, "not-finished", f"the {what} is still being written (the recorder "
                           "closes it a second or two after the mission ends; a recording whose "
                           "recorder stopped is made whole by `flyalong recover`): try again",
                           title="File not finished", headers={"Retry-After": "1"})
    return FileResponse(path, media_type=media_type, filename=path.name,
                        headers={"Cache-Control": "no-cache"})


@router.api_route(
    "/missions/{mission_id}/recording", methods=["GET", "HEAD"], summary="The mission's MCAP recording",
    description="The file the recorder wrote (Foxglove opens it), once it is closed: until then "
                "409 `not-finished` with Retry-After (never a file still being written); 404 "
                "`not-recorded` with the reason for a mission no recorder could write (the "
                "mission's `recording.state`). HTTP Range requests are served (206).",
    response_class=FileResponse,
    responses={200: {"content": {"application/x-mcap": {"schema": {"type": "string", "format": "binary"}}},
                     "description": "The recording"},
               206: {"content": {"application/x-mcap": {"schema": {"type": "string", "format": "binary"}}},
                     "description": "Part of the recording"},
               416: {"description": "Range Not Satisfiable"},
               **responses(401, 404, 409)})
def recording(mission_id: str, ctx: Annotated[Context, Depends(context)]) -> FileResponse:
    path = _recording(ctx, mission_id)
    return whole(path, path, artifacts.MEDIA["recording"], "recording")


@router.api_route(
    "/missions/{mission_id}/states.csv", methods=["GET", "HEAD"], summary="The mission's text log",
    description="One row per state, the columns of docs/messages.md (open it in a spreadsheet), "
                "once the recording is closed (409 `not-finished` with Retry-After before).",
    response_class=FileResponse,
    responses={200: {"content": {"text/csv": {"schema": {"type": "string"}}}, "description": "The text log"},
               206: {"content": {"text/csv": {"schema": {"type": "string"}}}, "description": "Part of it"},
               416: {"description": "Range Not Satisfiable"},
               **responses(401, 404, 409)})
def states_csv(mission_id: str, ctx: Annotated[Context, Depends(context)]) -> FileResponse:
    recording = _recording(ctx, mission_id)
    path = artifacts.text_log_of(recording)
    if not path.is_file():
        raise ProblemError(404, "no-text-log", f"the recorder wrote no text log for {mission_id!r}",
                           title="Text log not found")
    response = whole(path, recording, artifacts.MEDIA["states.csv"], "text log")
    ctx.store.set_artifact(mission_id, "states.csv", str(path), artifacts.MEDIA["states.csv"],
                           path.stat().st_size)
    return response


@router.get("/missions/{mission_id}/summary", response_model=MissionSummary,
            summary="The mission's summary", description="What the mission measured and how it "
            "ended; there once the mission has ended (404 before).", responses=responses(401, 404))
def summary(mission_id: str, ctx: Annotated[Context, Depends(context)]) -> MissionSummary:
    m = found(ctx, mission_id)
    if m.summary is None:
        raise ProblemError(404, "no-summary", f"mission {mission_id!r} has no summary "
                           f"({'it ended before it flew' if m.status in lifecycle.TERMINAL else m.status})",
                           title="Summary not found")
    return MissionSummary.model_validate(m.summary)


def _made(ctx: Context, mission_id: str, name: str, what: str) -> Path:
    """The mission's file `name` in the plots folder, made from its recording on the first
    request once the mission has ended (coverage.png and coverage.csv by make_coverage, the
    other plots by make_plots); 409 before, 404 with the reason when it cannot be made."""
    m = found(ctx, mission_id)
    out = ctx.config.plots_dir / mission_id
    target = artifacts.inside(ctx.config.plots_dir, out / name)
    if target.is_file():
        return target
    if m.status not in lifecycle.TERMINAL:
        raise ProblemError(409, "not-finished", f"mission {mission_id!r} is {m.status}: its {what} "
                           "are made once it has ended", title="Mission not finished")
    path = _recording(ctx, mission_id)
    if not artifacts.finished(path):
        raise ProblemError(409, "not-finished", "the recorder has not finished the recording yet "
                           "(it does a second or two after the mission ends)",
                           title="Recording not finished")
    coverage = name.startswith(f"{artifacts.COVERAGE_PLOT}.")
    with artifacts.plot_lock(mission_id):
        if not target.is_file():
            try:
                made = (artifacts.make_coverage if coverage else artifacts.make_plots)(path, out)
            except artifacts.ArtifactMissing as err:
                raise ProblemError(404, "no-plot", str(err), title="Plot not available") from None
            for p in made:
                media = artifacts.MEDIA.get(p.name, "image/png")
                ctx.store.set_artifact(mission_id, p.name, str(p), media, p.stat().st_size)
    if not target.is_file():
        raise ProblemError(404, "no-plot", f"no {name} for {mission_id!r} (no clearances were "
                           "recorded)" if name == "clearance.png" else f"no {name}",
                           title="Plot not available")
    return target


@router.get(
    "/missions/{mission_id}/plots/{name}.png", summary="A plot of the mission",
    description="The plots `flyalong simulate` writes, made from the recording once the mission "
                "has ended (the first request takes a few seconds). `coverage`: the region's "
                "looks as a heat map with the footprint's path, for a mission with a `coverage` "
                "(its flown states counted again, checked against the summary's figures; 404 "
                "`no-plot` for a mission without one, or whose coverage is unchecked).",
    response_class=FileResponse,
    responses={200: {"content": {"image/png": {"schema": {"type": "string", "format": "binary"}}},
                     "description": "The plot"},
               **responses(401, 404, 409)})
def plot(mission_id: str, name: PlotName, ctx: Annotated[Context, Depends(context)]) -> FileResponse:
    return FileResponse(_made(ctx, mission_id, f"{name}.png", "plots"), media_type="image/png")


@router.get(
    "/missions/{mission_id}/coverage.csv", summary="The mission's coverage, sample by sample",
    description="One row per surface sample of the coverage region, as `flyalong simulate` "
                "writes coverage.csv: position and normal in the target's "
                "frame, face, sightings, looks, best standoff and incidence. Made from the "
                "recording once the mission has ended (its states counted again, checked "
                "against the summary); 404 `no-plot` for a mission without a coverage, or whose "
                "coverage is unchecked.",
    response_class=FileResponse,
    responses={200: {"content": {"text/csv": {"schema": {"type": "string"}}},
                     "description": "The coverage samples"},
               **responses(401, 404, 409)})
def coverage_csv(mission_id: str, ctx: Annotated[Context, Depends(context)]) -> FileResponse:
    path = _made(ctx, mission_id, "coverage.csv", "coverage files")
    return FileResponse(path, media_type=artifacts.MEDIA["coverage.csv"],
                        filename=f"{mission_id}-coverage.csv")
