"""What every route works with: settings, the database, the bus side (the follower), the live
states and the event streams' wake-ups. One per API process, on `app.state.ctx`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from fastapi import Request

from .config import ApiConfig
from .follower import Follower
from .live import EventHub, LatestStates
from .store import Store

if TYPE_CHECKING:
    from .sweeps import Launcher


@dataclass
class Context:
    config: ApiConfig
    store: Store
    follower: Follower
    hub: EventHub
    states: LatestStates
    instance: str
    prefix: str
    sweeps: Launcher | None = None  # POST /sweeps: None where Ray is not to be used


def context(request: Request) -> Context:
    return request.app.state.ctx
