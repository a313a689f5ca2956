"""Whether a session reaches the bus (services.bus.Reach, from its transports' Links), and the
Links a real session reports when its router goes away and comes back."""

from __future__ import annotations

import pytest

from services.bus import Bus, BusConfig, Inbox, Link, Reach
from tests.support.system import free_port
from tests.support.waits import until


def test_cut_once_the_last_transport_closes_and_back_when_one_opens():
    r = Reach()
    assert r.on(Link("router", True), 0.0) is None
    assert r.on(Link("peer", True), 1.0) is None
    assert r.on(Link("peer", False), 2.0) is None  # the router is still there
    assert r.on(Link("router", False), 3.0) == "cut" and r.cut_since == 3.0
    assert r.on(Link("router", False), 4.0) is None  # told twice: still the one cut
    assert r.on(Link("router-2", True), 5.0) == "back" and r.cut_since is None
    assert r.on(Link("peer", True), 6.0) is None


def test_a_session_that_never_had_a_transport_is_not_cut():
    r = Reach()
    assert r.on(Link("x", False), 0.0) is None and r.cut_since is None


def links(inbox: Inbox) -> list[Link]:
    out = []
    while (item := inbox.get(timeout=0.05)) is not None:
        out.append(item)
    return out


@pytest.mark.system
def test_a_client_sees_its_router_go_and_its_reconnection():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = BusConfig(mode="router", listen=(endpoint,), connect=())
    first = Bus(router)
    with Bus(BusConfig(mode="client", listen=(), connect=(endpoint,))) as client:
        seen: list[Link] = []
        inbox = client.watch_links(Inbox())
        reach = Reach()

        def change(want: str) -> bool:
            for link in links(inbox):
                seen.append(link)
                if reach.on(link, 0.0) == want:
                    return True
            return False

        until(lambda: seen or change(""), 10, "the router's transport, open")
        assert seen[0].up and reach.open == {seen[0].zid}
        first.close()
        until(lambda: change("cut"), 20, "the client cut off once its router closed")
        with Bus(router) as second:  # Zenoh reconnects by itself
            until(lambda: change("back"), 30, "the client back on the new router")
            assert reach.open == {str(second.session.info.zid())}
