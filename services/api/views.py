"""Database rows -> resources (services.api.resources)."""

from __future__ import annotations

import datetime as dt

from pydantic import TypeAdapter

from services.messages import CollisionSummary, MissionEvent, MissionSpec, MissionSummary, segments

from . import lifecycle, models, resources
from .artifacts import COVERAGE_PLOT, PLOTS
from .store import Store


def links(mission_id: str, coverage: bool = False) -> resources.MissionLinks:
    """`coverage`: the mission asks for one (its spec's `coverage`): its heat map among the
    plots, and its samples' CSV."""
    base = f"/missions/{mission_id}"
    names = (*PLOTS, COVERAGE_PLOT) if coverage else PLOTS
    return resources.MissionLinks(
        self=base, events=f"{base}/events", cancel=f"{base}/cancel", recording=f"{base}/recording",
        states_csv=f"{base}/states.csv", summary=f"{base}/summary",
        plots={name: f"{base}/plots/{name}.png" for name in names},
        coverage_csv=f"{base}/coverage.csv" if coverage else None)


def _activity(m: models.Mission) -> str | None:
    return m.activity if m.status not in ("completed", "failed", "cancelled") else None


def _verdict(m: models.Mission) -> str | None:
    return m.verdict if m.verdict in ("safe", "clearance-violated", "collision", "unchecked") else None


_TRAJECTORY = TypeAdapter(list[segments.Segment])


def planned_duration(spec: dict) -> float:
    """s simulated the spec asks for, from the stored document (it was valid when stored):
    only its trajectory is read again, for every row of a listing."""
    return segments.planned_duration(_TRAJECTORY.validate_python(spec.get("trajectory", [])))


def numbers(m: models.Mission) -> resources.KeyNumbers:
    s, c = m.summary or {}, m.collision or (m.summary or {}).get("collision") or {}
    circle = (s.get("circles") or [{}])[0]
    return resources.KeyNumbers(
        planned_duration=planned_duration(m.spec), duration=s.get("duration"),
        wall_time=s.get("wall_time"), min_clearance=c.get("min_distance"),
        safety_clearance=c.get("safety_clearance", m.spec.get("safety_clearance")),
        circle_base_rotation_deg=circle.get("base_rotation_deg"),
        circle_return_error=circle.get("ee_return_error"),
        base_rotation_deg=s.get("base_rotation_deg"), base_translation=s.get("base_translation"),
        max_err_pos=s.get("max_err_pos"), max_err_rot_deg=s.get("max_err_rot_deg"),
        max_com_drift=s.get("max_com_drift"))


def brief(m: models.Mission) -> resources.MissionBrief:
    return resources.MissionBrief(id=m.id, status=m.status, reason=m.reason,  # type: ignore[arg-type]
                                  verdict=_verdict(m), robot=m.robot,  # type: ignore[arg-type]
                                  description=m.description, created=m.created, updated=m.updated,
                                  sim_time=m.sim_time, activity=_activity(m),  # type: ignore[arg-type]
                                  numbers=numbers(m),
                                  links=links(m.id, m.spec.get("coverage") is not None))


def recording(events: list[MissionEvent]) -> resources.Recording:
    """The mission's recording state (lifecycle.recording_state) as the resource says it."""
    r = lifecycle.recording_state(events)
    return resources.Recording(
        state=r.state, recorder=r.recorder, reason=r.reason,
        handovers=[resources.Handover(recorder=h.recorder, detail=h.detail,
                                      at=dt.datetime.fromtimestamp(h.wall_time, dt.UTC))
                   for h in r.handovers])


def recording_of(store: Store, mission_id: str) -> resources.Recording:
    return recording([e for _, _, e in store.timeline(mission_id)])


def mission(store: Store, m: models.Mission, fresh: MissionSpec | None = None) -> resources.Mission:
    """`fresh`: the spec of a mission just admitted, so no events and no files yet (no need to
    ask the database) and its spec as validated (no need to validate the stored one again)."""
    timeline = [] if fresh is not None else [resources.EventRecord(seq=seq, received=received, event=e)
                                 for seq, received, e in store.timeline(m.id)]
    return resources.Mission(
        id=m.id, status=m.status, reason=m.reason, detail=m.detail,  # type: ignore[arg-type]
        verdict=_verdict(m), robot=m.robot, description=m.description,  # type: ignore[arg-type]
        origin=m.origin, created=m.created, updated=m.updated,  # type: ignore[arg-type]
        started=m.started, ended=m.ended, cancel_requested=m.cancel_requested, sim_time=m.sim_time,
        activity=_activity(m),  # type: ignore[arg-type]
        spec=fresh if fresh is not None else MissionSpec.model_validate(m.spec), events=timeline,
        summary=MissionSummary.model_validate(m.summary) if m.summary else None,
        collision=CollisionSummary.model_validate(m.collision) if m.collision else None,
        artifacts={} if fresh is not None else {name: a.size for name, a in store.artifacts(m.id).items()},
        recording=recording([r.event for r in timeline]),
        numbers=numbers(m), links=links(m.id, m.spec.get("coverage") is not None))
