"""What a new user met in the viewer, in its pure core (no browser, no bus): Live on a mission
that is over, one unit for clearance (mm), a replay's spec and plan and its pace, and one
outcome (status and verdict) wherever a mission is shown. The browser's side of the same
problems: test_viewer_ux_browser."""

from __future__ import annotations

import numpy as np
import pytest

from services.messages import CollisionSummary, Keys, encode, mission_event
from services.viewer import mission as ms
from services.viewer import model as vm
from services.viewer import panel as p
from tests.support.missions import short_paper
from tests.support.viewer import ManualClock, feed, mission_messages


@pytest.fixture(scope="module")
def short_messages(paper_spec):
    return mission_messages(short_paper(paper_spec))


def texts(model: vm.ViewerModel) -> tuple[str, str]:
    """The status panel and the mission list, as the GUI shows them."""
    f = model.frame()
    return p.status_markdown(f, model.missions.get(f.view_id)), p.missions_markdown(model.listing())


# ---- Live on a finished mission


def test_live_on_a_finished_mission_shows_its_end_live_not_paused(short_messages):
    clock = ManualClock()
    model = vm.ViewerModel(clock=clock)
    feed(model, short_messages)
    v = model.missions["paper-short"]
    assert v.status == "completed" and not v.streaming
    last = v.span()[1]
    model.control("pause")
    model.control("seek", 5.0)
    assert model.frame().mode == "paused"
    model.control("live")
    clock.now += 3.0
    f = model.frame()
    assert f.mode == "live" and f.t == last  # the newest state: the mission's end, and it stays
    status, _ = texts(model)
    assert "● live · mission over" in status and "paused" not in status


def test_a_recording_at_its_end_says_so():
    v = ms.MissionView("x (x.mcap)", "x", "x.mcap", 64)
    f = vm.Frame("x (x.mcap)", 3.0, "live", 1.0, (0.0, 3.0))
    assert p.mode_label(f, v) == "● end of recording"
    f.streaming = True
    assert p.mode_label(f, v) == "● live"


# ---- clearance in mm


def test_clearance_is_in_mm_in_the_status_the_scene_and_the_plots(short_messages):
    model = vm.ViewerModel()
    feed(model, short_messages)
    clearances = [m for t, m in short_messages if t == "clearance"]
    f = model.frame()
    assert f.clearance is not None
    status, _ = texts(model)
    assert f"{f.clearance[2] * 1e3:.1f} mm" in status and " cm" not in status
    assert ms.format_mm(0.0714) == "71.4 mm"
    pl = model.plots()
    assert pl.clearance_mm[-1] == pytest.approx(clearances[-1].min_distance * 1e3)
    assert pl.margin_mm == pytest.approx(50.0)  # the paper mission's 0.05 m


# ---- a replay: its spec and plan on the replay keys, its pace


def test_a_spec_and_plan_from_the_replay_keys_draw_the_target_and_path(short_messages):
    """What the viewer service does with `<prefix>/replays/<id>/spec|plan`."""
    keys = Keys("lab")
    model = vm.ViewerModel()
    for topic, message in short_messages:
        key = keys.replay("again", topic) if topic in ("spec", "plan") else keys.mission("again", topic)
        payload = encode(message.model_copy(update={"id": "again"} if topic == "spec" else
                                            {"mission_id": "again"} if hasattr(message, "mission_id")
                                            else {}))
        parsed = keys.parse_mission(key)
        if parsed is not None:
            model.ingest(*parsed, payload)
        else:
            model.ingest(*keys.parse_replay(key), payload, replay=True)
    v = model.missions["again"]
    assert v.replay and v.spec is not None and v.plan is not None
    assert "spec" not in v.problems  # no "no spec received"
    f = model.frame()
    assert f.target_model == "target" and len(model.overlays(f.t).path) > 1
    status, listing = texts(model)
    assert "**again** (replay)" in status and "| again | replay | completed |" in listing


def test_a_spec_after_the_first_states_takes_back_the_no_spec_problem(short_messages):
    model = vm.ViewerModel()
    spec = next(m for t, m in short_messages if t == "spec")
    feed(model, [(t, m) for t, m in short_messages if t == "state"][:5])
    assert "no spec received" in model.missions["paper-short"].problems["spec"].text
    model.ingest("paper-short", "spec", encode(spec), replay=True)
    assert "spec" not in model.missions["paper-short"].problems
    assert model.frame().target_model == "target"


def test_the_same_id_again_after_its_end_is_a_new_run(short_messages):
    model = vm.ViewerModel()
    feed(model, short_messages)
    assert model.missions["paper-short"].status == "completed"
    spec = next(m for t, m in short_messages if t == "spec")
    model.ingest("paper-short", "spec", encode(spec), replay=True)  # replayed without --id
    states = [m for t, m in short_messages if t == "state"]
    feed(model, [("state", s) for s in states[:10]])
    v = model.missions["paper-short"]
    assert v.status == "running" and v.outcome is None and v.verdict_text == ""
    assert v.states_received == 10 and "state" not in v.problems  # no "time goes back"
    assert model.frame().mode == "live"


def test_the_pace_is_measured_from_the_states_as_they_arrive(short_messages):
    """A 4x replay of a mission flown at real-time factor 1: its events say "real-time factor
    1" (the flight then); the status says the pace the states come at now."""
    clock = ManualClock()
    model = vm.ViewerModel(clock=clock)
    early = [(t, m) for t, m in short_messages if t != "state"][:4]  # spec, accepted, plan, ...
    feed(model, early)
    model.ingest("paper-short", "plan", encode(next(m for t, m in short_messages if t == "plan")),
                 replay=True)
    running = mission_event("paper-short", "running", "kinematics/x", sim_time=0.0,
                            detail="24.500 s at real-time factor 1")
    model.ingest("paper-short", "events", encode(running))
    states = [m for t, m in short_messages if t == "state"]
    step = states[1].t - states[0].t
    for s in states[:150]:  # 3 s of mission time in 0.75 s of wall time
        model.ingest("paper-short", "state", encode(s))
        clock.now += step / 4.0
    f = model.frame()
    assert f.pace == pytest.approx(4.0, rel=0.02)
    status, _ = texts(model)
    assert "states replayed at 4× real time" in status
    assert "(as recorded: 24.500 s at real-time factor 1)" in status
    clock.now += 2.0  # the stream stops: no pace is claimed any more
    assert model.frame().pace is None
    meter = ms.PaceMeter()
    meter.add(0.0, 0.0)
    meter.add(0.1, 0.4)
    assert meter.pace() is None  # too short a look to say
    for k in range(1, 2000):  # bounded, and about the last seconds only
        meter.add(0.1 + k * 0.01, 0.4 + k * 0.01 * (1.0 if k < 1000 else 2.0))
    assert len(meter.samples) <= 256 and meter.pace() == pytest.approx(2.0, rel=0.01)


# ---- one outcome everywhere


def test_the_outcome_is_the_terminal_events_in_the_status_and_the_list(short_messages):
    """The collision service said safe, but the outcome (the terminal event) is unchecked
    (it did not see every state): `unchecked` is shown, in both places, never `safe`."""
    model = vm.ViewerModel()
    flown = [(t, m) for t, m in short_messages if t not in ("events", "summary", "verdict")]
    feed(model, flown)
    status, listing = texts(model)
    assert "verdict" not in status and "| - |" in listing  # not decided yet: no verdict
    model.ingest("paper-short", "verdict", encode(CollisionSummary(verdict="safe", safety_clearance=0.05)))
    end = mission_event("paper-short", "completed", "kinematics/x", verdict="unchecked",
                        detail="collision check missed 3 states")
    model.ingest("paper-short", "events", encode(end))
    later = mission_event("paper-short", "completed", "kinematics/y", verdict="safe")
    model.ingest("paper-short", "events", encode(later))  # decided once: nothing changes it
    status, listing = texts(model)
    assert "completed, verdict **? unchecked**" in status and "safe" not in status
    assert "| paper-short | live | completed | ? unchecked |" in listing and "safe" not in listing
    # A terminal event without a verdict (the mission ended before it flew): unchecked.
    model.ingest("early", "events", encode(mission_event("early", "failed", "planner/x", reason="invalid",
                                                         detail="radius: must be > 0")))
    _, listing = texts(model)
    assert "| early | live | failed | ? unchecked |" in listing
    for verdict, mark in (("safe", "✔ safe"), ("collision", "✖ collision"),
                          ("clearance-violated", "⚠ clearance-violated")):
        assert p.verdict_label(verdict) == mark


def test_a_finished_view_shows_the_same_outcome_after_reload(tmp_path, short_messages):
    """A recording of the same mission: the same status and verdict as live."""
    from services.viewer.recording import load_recording
    from tests.support.viewer import write_mcap

    live = vm.ViewerModel()
    feed(live, short_messages)
    path = write_mcap(tmp_path / "paper-short.mcap", "paper-short", short_messages)
    recorded = vm.ViewerModel()
    load_recording(recorded, path)
    a, b = live.missions["paper-short"], recorded.missions["paper-short (paper-short.mcap)"]
    assert (a.status, a.verdict_text) == (b.status, b.verdict_text) == ("completed", "safe")
    assert np.isfinite(b.margin)


def test_the_status_never_goes_back_when_events_cross(short_messages):
    """The kinematics' `running` can arrive before the planner's `planned` (two publishers;
    a recording keeps the order it saw): the mission stays `running`."""
    model = vm.ViewerModel()
    for kind, service, detail in (("accepted", "planner/a", ""),
                                  ("running", "kinematics/b", "24.500 s at real-time factor 4"),
                                  ("planned", "planner/a", "24.500 s, 3 segments")):
        model.ingest("crossed", "events", encode(mission_event("crossed", kind, service, detail=detail)))
    v = model.missions["crossed"]
    assert v.status == "running" and v.status_detail == "24.500 s at real-time factor 4"


def test_a_claim_is_no_stage_of_the_mission(short_messages):
    """Several instances claim a mission (`claimed`, at any time, in any order): the status
    still follows accepted, planned, running."""
    model = vm.ViewerModel()
    flown = [(t, m) for t, m in short_messages if t not in ("events", "summary", "verdict")]
    feed(model, flown[:3])
    for who in ("collision/c-1", "planner/p-1"):
        model.ingest("paper-short", "events", encode(mission_event("paper-short", "claimed", who)))
    model.ingest("paper-short", "events", encode(mission_event("paper-short", "running",
                                                               "kinematics/k-1", sim_time=0.0)))
    model.ingest("paper-short", "events", encode(mission_event("paper-short", "claimed",
                                                               "recorder/r-1")))
    assert model.missions["paper-short"].status == "running"
