"""/missions/{id}/series: the mission's recorded time series, thinned (series.py)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Query, Response
from starlette.concurrency import run_in_threadpool

from . import series
from .context import Context, context
from .problems import responses
from .routes_artifacts import _recording

router = APIRouter(tags=["artifacts"])


@router.get("/missions/{mission_id}/series", response_model=series.Series,
            summary="The mission's time series (joints, base pose, tracking error, clearance)",
            description="Read from its recording (as far as it is written while the mission "
                        "flies), thinned to at most `points` rows evenly spread (the first and the "
                        "last always). Units SI, angles in radians, quaternions x, y, z, w.",
            responses=responses(401, 404, 422))
async def get_series(mission_id: str, ctx: Annotated[Context, Depends(context)],
                     points: Annotated[int, Query(ge=2, le=series.MAX_POINTS)] = 2000) -> Response:
    path = await run_in_threadpool(_recording, ctx, mission_id)
    result = await run_in_threadpool(series.read, path, mission_id, points)
    return Response(result.model_dump_json(), media_type="application/json",
                    headers={"Cache-Control": "no-cache" if result.finished else "no-store"})
