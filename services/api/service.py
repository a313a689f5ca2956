"""The API service: the database, the follower (bus -> database) and uvicorn serving the app,
in one process with the bus session `run_service` opens. Its token is declared once the HTTP
port listens, so `flyalong up` prints the URL only when it answers."""

from __future__ import annotations

import threading
import time

import uvicorn
from sqlalchemy.engine import make_url
from sqlalchemy.exc import SQLAlchemyError

from services.bus import Bus
from services.bus.service import Service

from .app import create_app
from .config import load_api_config
from .context import Context
from .follower import Follower
from .live import EventHub, LatestStates
from .store import Store

START_TIMEOUT = 30.0
# s an idle kept-alive connection stays open. uvicorn's 5 s raced clients that pause between
# requests (a script verifying a downloaded recording, a dashboard tab): the server closed the
# connection as the next request went out on it, and the client got a reset. Above the 60 s
# idle timeout of common load balancers, so that they, not the API, close first.
KEEP_ALIVE = 75


class ApiService(Service):
    name = "api"

    def __init__(self, bus: Bus, stop: threading.Event, instance: str | None = None) -> None:
        super().__init__(bus, stop, instance)
        self.config = load_api_config()
        try:
            self.store = Store(self.config.database_url)
        except SQLAlchemyError as err:
            where = make_url(self.config.database_url).render_as_string(hide_password=True)
            raise SystemExit(f"[api] cannot use the database {where}: {err}") from None
        hub, states = EventHub(), LatestStates()
        self.follower = Follower(bus, self.store, states, hub, self.config.recordings, self.me,
                                 log=self.log)
        from .sweeps import Launcher, SweepBook

        self.sweeps = sweeps = Launcher(SweepBook(self.store), self.config.recordings,
                          log=self.log)
        ctx = Context(self.config, self.store, self.follower, hub, states, self.instance,
                      bus.keys.prefix, sweeps)
        self.server = uvicorn.Server(uvicorn.Config(
            create_app(ctx), host=self.config.host, port=self.config.port, log_level="warning",
            access_log=False, lifespan="on", timeout_graceful_shutdown=2,
            timeout_keep_alive=KEEP_ALIVE))
        self.follow_thread = threading.Thread(target=self.follower.run, args=(stop,), name="follower",
                                              daemon=True)
        self.follow_thread.start()
        self.http_thread = threading.Thread(target=self.server.run, name="http", daemon=True)
        self.http_thread.start()
        deadline = time.monotonic() + START_TIMEOUT
        while not self.server.started:
            if not self.http_thread.is_alive() or time.monotonic() > deadline:
                self.stop.set()
                self.store.close()
                raise SystemExit(f"[api] cannot listen on {self.config.host}:{self.config.port} "
                                 "(FLYALONG_API_HOST, FLYALONG_API_PORT): see the error above")
            time.sleep(0.02)
        where = self.store.engine.url.render_as_string(hide_password=True)
        self.log(f"serving {self.config.url} (database {where})")
        if not self.config.loopback and self.config.token is None:
            self.log(f"warning: listening on {self.config.host} without FLYALONG_API_TOKEN: "
                "anyone who reaches this address can submit and delete missions")

    def run(self) -> None:
        try:
            self.stop.wait()
        finally:
            self.server.should_exit = True
            # Ray first: its shutdown takes a second or two, and `flyalong up` kills a service
            # still running after its grace period (5 s), which would leave Ray's processes.
            self.sweeps.close()
            self.http_thread.join(timeout=5)
            self.follow_thread.join(timeout=5)
            self.follower.close()
            self.store.close()
