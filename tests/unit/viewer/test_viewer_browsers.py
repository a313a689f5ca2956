"""One viewer, many browsers: each browser's watch (its mission, play head and world) is its
own, the missions are shared; a browser that leaves lets its watch, panels and scene go. The
model's part without a browser; the app's on a real viser server with wire clients (each sees
only its own robot's poses)."""

from __future__ import annotations

import gc
import time
import weakref

import numpy as np
import pytest

from services.messages import encode
from services.viewer import mission as ms
from services.viewer import model as vm
from services.viewer.recording import find_recordings, load_recording
from services.viewer.world import INERTIAL, LVLH
from tests.support.missions import short_paper
from tests.support.viewer import ManualClock, mission_messages, write_mcap
from tests.support.waits import until


@pytest.fixture(scope="module")
def short_messages(paper_spec):
    return mission_messages(short_paper(paper_spec))


def stream(model: vm.ViewerModel, messages, mission_id: str, states: slice) -> None:
    """The spec, the plan and `states` of a mission as the bus carries them, no event: a live
    mission still streaming."""
    spec_plan = [(t, m) for t, m in messages if t in ("spec", "plan")]
    chosen = [(t, m) for t, m in messages if t == "state"][states]
    for topic, message in (spec_plan if states.start in (None, 0) else []) + chosen:
        if topic == "spec":
            message = message.model_copy(update={"id": mission_id})
        else:
            message = message.model_copy(update={"mission_id": mission_id})
        model.ingest(mission_id, topic, encode(message))


def state_times(messages) -> list[float]:
    return [m.t for t, m in messages if t == "state"]


def test_pausing_scrubbing_or_turning_one_watch_leaves_the_other_live(short_messages):
    clock = ManualClock()
    model = vm.ViewerModel(clock=clock)
    one, two = model.watch(), model.watch()
    stream(model, short_messages, "live-a", slice(0, 300))
    times = state_times(short_messages)
    assert one.selected == two.selected == "live-a" == model.selected  # each shows it by itself
    model.control("pause", watch=one)
    held = model.frame(one).t
    assert held == pytest.approx(times[299])
    clock.now += 5.0
    stream(model, short_messages, "live-a", slice(300, 600))
    a, b = model.frame(one), model.frame(two)
    assert (a.mode, a.t) == ("paused", held)  # the paused one holds
    assert (b.mode, b.t) == ("live", pytest.approx(times[599]))  # the other follows the stream
    assert b.state[ms.T] == pytest.approx(times[599]) and a.state[ms.T] == pytest.approx(held)
    model.control("seek", 2.0, watch=two)  # scrub the other: a live one pauses there
    model.control("play", watch=one)
    clock.now += 1.0
    assert (model.frame(two).mode, model.frame(two).t) == ("paused", 2.0)
    assert (model.frame(one).mode, model.frame(one).t) == ("playing", pytest.approx(held + 1.0))
    model.control("speed", 5.0, watch=one)
    assert model.frame(two).speed == 1.0
    model.set_world(INERTIAL, watch=one)
    assert model.frame(one).world == INERTIAL and model.frame(two).world == LVLH
    assert model.world == LVLH  # nor the default's
    with pytest.raises(ValueError, match="unknown world 'sideways'"):
        model.set_world("sideways", watch=two)


def test_each_watch_keeps_the_mission_it_picked(short_messages):
    clock = ManualClock()
    model = vm.ViewerModel(clock=clock)
    one, two = model.watch(), model.watch()
    stream(model, short_messages, "first", slice(0, 100))
    stream(model, short_messages, "second", slice(0, 100))  # while the first streams: no switch
    assert one.selected == two.selected == "first"
    model.select("second", watch=one)
    assert model.frame(one).view_id == "second" and model.frame(two).view_id == "first"
    assert one.chosen and not two.chosen
    # The first ends; a third starts: the watch that picked nothing moves on to it, the other
    # keeps the one it picked.
    for topic, message in short_messages:
        if topic == "events" and message.terminal:
            model.ingest("first", "events", encode(message.model_copy(update={"mission_id": "first"})))
    stream(model, short_messages, "third", slice(0, 50))
    assert two.selected == "third" and one.selected == "second"
    # The same id flown again after it ended: a watch on it follows the new run live.
    for topic, message in short_messages:
        if topic == "events" and message.terminal:
            model.ingest("second", "events", encode(message.model_copy(update={"mission_id": "second"})))
    model.control("pause", watch=one)
    stream(model, short_messages, "second", slice(0, 20))
    assert one.selected == "second" and model.frame(one).mode == "live"
    assert model.frame(one).t == pytest.approx(state_times(short_messages)[19])


def test_a_browser_starts_on_the_defaults_mission_and_lets_its_watch_go(tmp_path, short_messages):
    clock = ManualClock()
    model = vm.ViewerModel(clock=clock)
    [view] = load_recording(model, write_mcap(tmp_path / "rec.mcap", "paper-short", short_messages))
    first = state_times(short_messages)[0]
    model.control("speed", 2.0)
    clock.now += 3.0
    one = model.watch()  # a browser that connects later: the recording, played from its start
    assert one.selected == view and not one.chosen
    assert model.frame(one).mode == "playing" and model.frame(one).t == pytest.approx(first)
    assert model.frame(one).speed == 2.0 and model.frame().t == pytest.approx(first + 6.0)
    model.control("pause", watch=one)
    clock.now += 2.0
    assert model.frame().mode == "playing" and model.frame(one).mode == "paused"  # its own
    # A live mission: shown in the browser (nothing picked by hand there), not over the
    # recording the viewer was opened on; a browser that connects now starts on that one.
    stream(model, short_messages, "live-b", slice(0, 30))
    two = model.watch()
    assert one.selected == "live-b" and model.frame(one).mode == "live"
    assert model.selected == two.selected == view
    assert model.watches == [one, two]
    model.unwatch(one)
    model.unwatch(one)  # twice: nothing more to let go
    assert model.watches == [two]
    model.unwatch(two)
    assert model.watches == []
    # On a viewer following the bus, a browser that connects is live on the streaming mission.
    live = vm.ViewerModel(clock=clock)
    stream(live, short_messages, "live-c", slice(0, 30))
    three = live.watch()
    assert three.selected == "live-c" and live.frame(three).mode == "live"
    assert live.frame(three).t == pytest.approx(state_times(short_messages)[29])


def test_a_recording_opened_in_one_browser_is_shown_there_and_the_viewers_own_in_the_rest(
        tmp_path, short_messages):
    model = vm.ViewerModel(clock=ManualClock())
    one, two, three = model.watch(), model.watch(), model.watch()
    first = write_mcap(tmp_path / "first.mcap", "paper-short", short_messages)
    [a] = load_recording(model, first, watch=one)  # opened in browser one
    assert one.selected == a and one.chosen and two.selected is None and model.selected is None
    model.select(a, watch=three)  # picked by hand in browser three
    model.control("pause", watch=three)
    [b] = load_recording(model, write_mcap(tmp_path / "second.mcap", "paper-short", short_messages))
    # The viewer's own (`flyalong view`, the API's playback): shown where nothing was picked.
    assert model.selected == b and two.selected == b
    assert one.selected == a and three.selected == a and model.frame(three).mode == "paused"


def test_eviction_keeps_every_browsers_mission(short_messages):
    model = vm.ViewerModel(max_missions=2, clock=ManualClock())
    spec = next(m for t, m in short_messages if t == "spec")
    watches = [model.watch() for _ in range(3)]
    for i, w in enumerate(watches):
        model.ingest(f"m{i}", "spec", encode(spec.model_copy(update={"id": f"m{i}"})))
        model.select(f"m{i}", watch=w)
    # Three missions shown in three browsers, two kept at most: none of them goes; each new one
    # is kept (to be seen) until the next comes.
    assert [model.frame(w).view_id for w in watches] == ["m0", "m1", "m2"]
    for i in range(3, 6):
        model.ingest(f"m{i}", "spec", encode(spec.model_copy(update={"id": f"m{i}"})))
        assert set(model.missions) == {"m0", "m1", "m2", f"m{i}"}
    assert [model.frame(w).view_id for w in watches] == ["m0", "m1", "m2"]
    for w in watches:
        model.unwatch(w)
    model.ingest("m9", "spec", encode(spec.model_copy(update={"id": "m9"})))
    assert len(model.missions) == 2  # let go, they are evicted again


def test_the_recordings_list_skips_a_file_gone_since_it_was_listed(tmp_path, short_messages):
    """Each browser that connects looks for recordings: a file that goes between the listing
    and the look at its time (a recorder's rename, a deletion) is left out, never an error
    that would leave the browser without its panels."""
    kept = write_mcap(tmp_path / "kept.mcap", "paper-short", short_messages)
    (tmp_path / "gone.mcap").symlink_to(tmp_path / "nowhere.mcap")  # listed, not there
    assert find_recordings(tmp_path) == [kept]


# ---- the app: a viser server, browsers as wire clients


@pytest.mark.system  # a viser server on a port
def test_two_browsers_draw_their_own_robot_and_one_that_leaves_is_let_go(tmp_path, short_messages,
                                                                         monkeypatch):
    from services.viewer import scene as vs
    from services.viewer.app import ViewerApp
    from tests.support.system import free_port
    from tests.support.viser_client import WireClient

    model = vm.ViewerModel()
    app = ViewerApp(model, port=free_port(), recordings=tmp_path)
    clients: list[WireClient] = []
    try:
        load_recording(model, write_mcap(tmp_path / "rec.mcap", "paper-short", short_messages))
        for n in (1, 2):
            clients.append(WireClient(f"ws://127.0.0.1:{app.port}"))
            until(lambda n=n: len(app.browsers) == n, 15, "the browser's panels")
        (id_a, a), (id_b, b) = sorted(app.browsers.items())
        client_a, client_b = clients  # viser numbers its clients as they connect
        states = [m for t, m in short_messages if t == "state"]
        at = {s.t: s for s in states}
        t_a, t_b = states[100].t, states[900].t
        model.control("pause", watch=a.watch)
        model.control("seek", t_a, watch=a.watch)
        model.control("pause", watch=b.watch)
        model.control("seek", t_b, watch=b.watch)
        app.render()
        # Each wire client is sent its own browser's base pose, and only that.
        until(lambda: client_a.updates and client_b.updates
              and client_a.updates[-1][1] == pytest.approx(at[t_a].base.position[0])
              and client_b.updates[-1][1] == pytest.approx(at[t_b].base.position[0]), 10,
              "each browser's robot at its own time")
        assert at[t_a].base.position[0] != pytest.approx(at[t_b].base.position[0], abs=1e-6)
        assert np.allclose(a.scene.nodes["/chaser/base"].position, at[t_a].base.position)
        assert np.allclose(b.scene.nodes["/chaser/base"].position, at[t_b].base.position)
        # Both on the same state: its poses are computed once for the two.
        computed = []
        poses = vs.RobotScene.poses
        monkeypatch.setattr(vs.RobotScene, "poses", lambda self, q: computed.append(1) or poses(self, q))
        model.control("seek", states[500].t, watch=a.watch)
        model.control("seek", states[500].t, watch=b.watch)
        app.render()
        assert len(computed) == 1
        assert np.allclose(a.scene.nodes["/chaser/base"].position, b.scene.nodes["/chaser/base"].position)
        # Browser a leaves: its watch, panels and scene go; b is drawn on.
        gone = weakref.ref(a)
        del a
        client_a.close()
        until(lambda: list(app.browsers) == [id_b], 10, "browser a let go")
        assert model.watches == [b.watch]
        until(lambda: gc.collect() >= 0 and gone() is None, 10, "browser a's objects freed")
        model.control("seek", t_a, watch=b.watch)
        app.render()
        until(lambda: client_b.updates[-1][1] == pytest.approx(at[t_a].base.position[0]), 10,
              "b drawn on")
        # Browsers that come and go leave nothing behind.
        for _ in range(3):
            c = WireClient(f"ws://127.0.0.1:{app.port}")
            until(lambda: len(app.browsers) == 2, 15, "another browser")
            app.render()
            c.close()
            until(lambda: len(app.browsers) == 1, 10, "it let go")
        assert model.watches == [b.watch] and len(app.server.get_clients()) == 1
    finally:
        for c in clients:
            c.close()
        app.close()


@pytest.mark.system  # a viser server on a port
def test_a_viewer_nobody_watches_draws_nothing(tmp_path, short_messages):
    """No browser, no drawing: the render costs a look at the browsers (a viewer that renders
    for nobody would spend the missions' CPU)."""
    from services.viewer.app import ViewerApp
    from tests.support.system import free_port

    model = vm.ViewerModel()
    app = ViewerApp(model, port=free_port(), recordings=tmp_path)
    try:
        load_recording(model, write_mcap(tmp_path / "rec.mcap", "paper-short", short_messages))
        frames = []
        model_frame = model.frame
        model.frame = lambda watch=None: frames.append(watch) or model_frame(watch)  # type: ignore[method-assign]
        start = time.monotonic()
        while time.monotonic() - start < 0.2:
            app.render()
        assert frames == [] and app.browsers == {}
    finally:
        app.close()
