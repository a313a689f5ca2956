"""/robots and /presets: what missions are built from."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends
from fastapi.responses import FileResponse

from services.messages import MissionSpec

from . import catalog
from .context import Context, context
from .problems import ProblemError, responses
from .resources import JointInfo, PresetInfo, RobotInfo

router = APIRouter(tags=["catalog"])


def _robot_info(name: str) -> RobotInfo:
    import pinocchio as pin

    r = catalog.robot(name)
    if r is None:
        raise ProblemError(404, "not-found", f"no robot {name!r} (GET /robots lists them)",
                           title="Robot not found")
    joints = [JointInfo(name=j, lower=float(r.lower[i]), upper=float(r.upper[i]),
                        velocity=float(r.rate_limit[i])) for i, j in enumerate(r.joint_names)]
    frames = [f.name for f in r.model.frames if f.type in (pin.FrameType.OP_FRAME, pin.FrameType.BODY)]
    return RobotInfo(name=name, model=r.name, dof=r.n, mass=r.mass, joints=joints, frames=frames,
                     collision_bodies=r.collision.ngeoms, urdf=f"/robots/{name}/urdf")


@router.get("/robots", response_model=list[RobotInfo], summary="The robots missions can fly",
            responses=responses(401))
def robots(ctx: Annotated[Context, Depends(context)]) -> list[RobotInfo]:
    return [_robot_info(n) for n in catalog.robot_names()]


@router.get("/robots/{name}", response_model=RobotInfo, summary="A robot: joints, limits, frames",
            responses=responses(401, 404))
def robot(name: str, ctx: Annotated[Context, Depends(context)]) -> RobotInfo:
    return _robot_info(name)


@router.get("/robots/{name}/urdf", summary="A robot's URDF", response_class=FileResponse,
            responses={200: {"content": {"application/xml": {"schema": {"type": "string"}}},
                             "description": "The URDF"}, **responses(401, 404)})
def robot_urdf(name: str, ctx: Annotated[Context, Depends(context)]) -> FileResponse:
    r = catalog.robot(name)
    if r is None:
        raise ProblemError(404, "not-found", f"no robot {name!r}", title="Robot not found")
    return FileResponse(r.urdf, media_type="application/xml", filename=r.urdf.name)


@router.get("/presets", response_model=list[PresetInfo], summary="Mission presets",
            description="Submit one with `POST /missions {\"preset\": NAME, \"overrides\": {...}}`.",
            responses=responses(401))
def presets(ctx: Annotated[Context, Depends(context)]) -> list[PresetInfo]:
    out = []
    for name in catalog.preset_names():
        spec = catalog.preset(name)
        if spec is not None:
            out.append(PresetInfo(name=name, id=spec.id, description=spec.description, robot=spec.robot,
                                  duration=catalog.preset_duration(spec), spec=f"/presets/{name}"))
    return out


@router.get("/presets/{name}", response_model=MissionSpec, summary="A preset's MissionSpec",
            responses=responses(401, 404))
def preset(name: str, ctx: Annotated[Context, Depends(context)]) -> MissionSpec:
    spec = catalog.preset(name)
    if spec is None:
        raise ProblemError(404, "not-found", f"no preset {name!r} (GET /presets lists them)",
                           title="Preset not found")
    return spec
