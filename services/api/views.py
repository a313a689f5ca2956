"""Database rows -> resources (services.api.resources)."""

from __future__ import annotations

from services.messages import CollisionSummary, MissionSpec, MissionSummary

from . import models, resources
from .artifacts import PLOTS
from .store import Store


def links(mission_id: str) -> resources.MissionLinks:
    base = f"/missions/{mission_id}"
    return resources.MissionLinks(
        self=base, events=f"{base}/events", cancel=f"{base}/cancel", recording=f"{base}/recording",
        states_csv=f"{base}/states.csv", summary=f"{base}/summary",
        plots={name: f"{base}/plots/{name}.png" for name in PLOTS})


def _verdict(m: models.Mission) -> str | None:
    return m.verdict if m.verdict in ("safe", "clearance-violated", "collision", "unchecked") else None


def brief(m: models.Mission) -> resources.MissionBrief:
    return resources.MissionBrief(id=m.id, status=m.status, reason=m.reason,  # type: ignore[arg-type]
                                  verdict=_verdict(m), robot=m.robot,  # type: ignore[arg-type]
                                  description=m.description, created=m.created, updated=m.updated,
                                  sim_time=m.sim_time, links=links(m.id))


def mission(store: Store, m: models.Mission, fresh: bool = False) -> resources.Mission:
    """`fresh`: just admitted, so no events and no files yet (no need to ask the database)."""
    timeline = [] if fresh else [resources.EventRecord(seq=seq, received=received, event=e)
                                 for seq, received, e in store.timeline(m.id)]
    return resources.Mission(
        id=m.id, status=m.status, reason=m.reason, detail=m.detail,  # type: ignore[arg-type]
        verdict=_verdict(m), robot=m.robot, description=m.description,  # type: ignore[arg-type]
        origin=m.origin, created=m.created, updated=m.updated,  # type: ignore[arg-type]
        started=m.started, ended=m.ended, cancel_requested=m.cancel_requested, sim_time=m.sim_time,
        spec=MissionSpec.model_validate(m.spec), events=timeline,
        summary=MissionSummary.model_validate(m.summary) if m.summary else None,
        collision=CollisionSummary.model_validate(m.collision) if m.collision else None,
        artifacts={} if fresh else {name: a.size for name, a in store.artifacts(m.id).items()},
        links=links(m.id))
