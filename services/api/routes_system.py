"""/health, /metrics and /system: is the system whole, how busy it is, what runs where."""

from __future__ import annotations

import platform
import socket
from typing import Annotated

from fastapi import Depends
from fastapi.responses import PlainTextResponse

from services.settings import Settings

from .context import Context, context
from .problems import ProblemError, responses
from .resources import BusInfo, Health, ServiceHealth, SystemInfo

NEEDED = ("planner", "kinematics")  # without these no mission flies
EXPECTED = ("planner", "kinematics", "monitor", "collision", "recorder")


HEALTH_DESCRIPTION = ("From the bus's liveliness tokens. `degraded` when a service a mission needs "
                      "(planner, kinematics) has no instance; 503 when the database fails.")
METRICS_RESPONSES = {200: {"content": {"text/plain": {"schema": {"type": "string"}}},
                           "description": "Prometheus text format 0.0.4"}, **responses(401)}


def health(ctx: Annotated[Context, Depends(context)]) -> Health:
    try:
        ctx.store.ping()
    except Exception as err:  # noqa: BLE001 - whatever the driver raises
        raise ProblemError(503, "database-unavailable", f"the database does not answer: {err}",
                           title="Service Unavailable") from None
    services = ctx.follower.services()
    missing = [s for s in EXPECTED if not services.get(s)]
    return Health(status="degraded" if any(s in missing for s in NEEDED) else "ok",
                  api=f"api/{ctx.instance}", database=ctx.store.backend, bus_prefix=ctx.prefix,
                  services={s: ServiceHealth(instances=i) for s, i in services.items()},
                  missing=missing)


def _metric(lines: list[str], name: str, kind: str, help_: str, samples: list[tuple[str, float]]) -> None:
    lines.append(f"# HELP {name} {help_}")
    lines.append(f"# TYPE {name} {kind}")
    for labels, value in samples:
        lines.append(f"{name}{labels} {value:g}")


def metrics(ctx: Annotated[Context, Depends(context)]) -> PlainTextResponse:
    counts = ctx.store.counts()
    f = ctx.follower
    c = f.counters
    lines: list[str] = []
    _metric(lines, "flyalong_missions", "gauge", "Missions in the database by status.",
            [(f'{{status="{s}"}}', n) for s, n in counts.items()])
    waiting = sum(counts[s] for s in ("submitted", "accepted", "queued", "planned"))
    _metric(lines, "flyalong_missions_waiting", "gauge",
            "Missions accepted but not yet flying (the queue FLYALONG_API_MAX_WAITING bounds).",
            [("", waiting)])
    _metric(lines, "flyalong_missions_waiting_limit", "gauge", "FLYALONG_API_MAX_WAITING.",
            [("", ctx.config.max_waiting)])
    _metric(lines, "flyalong_states_per_second", "gauge",
            "RobotStates received from the bus per second (last 5 s, all missions).",
            [("", round(ctx.states.rate(), 3))])
    _metric(lines, "flyalong_states_received_total", "counter", "RobotStates received from the bus.",
            [("", ctx.states.total)])
    _metric(lines, "flyalong_events_stored_total", "counter", "Mission events stored.", [("", c.events)])
    _metric(lines, "flyalong_events_duplicate_total", "counter", "Mission events heard again (not stored).",
            [("", c.duplicates)])
    _metric(lines, "flyalong_events_unknown_total", "counter",
            "Events of missions the database does not know (their spec was never seen).", [("", c.unknown)])
    _metric(lines, "flyalong_events_backfilled_total", "counter",
            "Events taken from recordings after a restart.", [("", c.backfilled)])
    _metric(lines, "flyalong_specs_published_total", "counter", "Specs published (first and again).",
            [("", c.specs_sent)])
    _metric(lines, "flyalong_cancels_published_total", "counter", "Cancel requests published.",
            [("", c.cancels_sent)])
    _metric(lines, "flyalong_follower_queue_depth", "gauge",
            "Bus messages waiting for the API's follower thread.", [("", f.inbox.queue.qsize())])
    _metric(lines, "flyalong_follower_dropped_total", "counter",
            "Bus messages the follower's full queue dropped.", [("", f.inbox.dropped)])
    _metric(lines, "flyalong_sse_clients", "gauge", "Event streams open.", [("", ctx.hub.clients)])
    _metric(lines, "flyalong_service_instances", "gauge", "Live instances per service (liveliness).",
            [(f'{{service="{s}"}}', len(i)) for s, i in f.services().items()])
    return PlainTextResponse("\n".join(lines) + "\n", media_type="text/plain; version=0.0.4")


SYSTEM_PACKAGES = ("flyalong", "pin", "coal", "eclipse-zenoh", "mcap", "viser", "fastapi", "uvicorn",
                   "sqlalchemy", "pydantic", "numpy")


def _versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for name in SYSTEM_PACKAGES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "not installed"
    return out


def system(ctx: Annotated[Context, Depends(context)]) -> SystemInfo:
    from sqlalchemy.engine import make_url

    from services.planner.limits import Limits
    from services.viewer.config import ViewerConfigError, load_viewer_config

    bus = ctx.follower.bus.config
    settings = Settings.from_env()
    work = Limits.of(settings)
    try:
        viewer = settings.VIEWER_URL or load_viewer_config().url
    except ViewerConfigError:
        viewer = None
    return SystemInfo(
        api=f"api/{ctx.instance}", host=socket.gethostname(), url=ctx.config.url, versions=_versions(),
        bus=BusInfo(mode=bus.mode, connect=list(bus.connect), listen=list(bus.listen), prefix=bus.prefix),
        database=make_url(ctx.store.url).render_as_string(hide_password=True),
        recordings=str(ctx.config.recordings.resolve()), viewer=viewer,
        limits={"max_waiting": ctx.config.max_waiting, "max_steps": work.max_steps,
                "max_states": work.max_states, "max_body": ctx.config.max_body},
        token=ctx.config.token is not None)
