"""What every route works with: settings, the database, the bus side (the follower), the live
states and the event streams' wake-ups. One per API process, on `app.state.ctx`."""

from __future__ import annotations

from dataclasses import dataclass

from fastapi import Request

from .config import ApiConfig
from .follower import Follower
from .live import EventHub, LatestStates
from .store import Store


@dataclass
class Context:
    config: ApiConfig
    store: Store
    follower: Follower
    hub: EventHub
    states: LatestStates
    instance: str
    prefix: str


def context(request: Request) -> Context:
    return request.app.state.ctx
