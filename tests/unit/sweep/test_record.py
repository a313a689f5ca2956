"""A sweep's `record` (all | failed | none) and the flight a run makes when nobody records it:
the same outcome as the recorded flight, float for float, with no state built; the recordings
written where asked and only there. On Ray: tests/system/test_sweep_ray.py."""

from __future__ import annotations

import pytest
import yaml

from services.cli import main
from services.messages import MissionFileError, MissionSpec, MissionSummary, RobotState, SweepSpec, decode
from services.messages import load_mission as load_mission_file
from services.recorder.reading import read_all, verify
from services.simulate import run_mission
from services.sweep import expand
from services.sweep.executor import outcome
from services.sweep.loading import load_sweep
from services.sweep.report import build, describe_recordings
from services.sweep.task import COVERAGE_NOT_ASKED, execute
from tests.support.missions import same, short_paper, turned_then_restabilized
from tests.support.paths import PAPER, ROOT

PRESET = ROOT / "models" / "sweeps" / "paper-dispersions.yaml"
STREAMS = {"state", "clearance"}


def short() -> MissionSpec:
    return short_paper(load_mission_file(PAPER), rate_hz=250.0)


def hit_carrier() -> MissionSpec:
    return load_mission_file(ROOT / "models" / "missions" / "hit-carrier.yaml")


def flown(spec: MissionSpec, **kw):
    topics: list[str] = []
    events: list[str] = []

    def observe(topic: str, message) -> None:
        topics.append(topic)
        if topic == "events":
            events.append(message.kind)

    return run_mission(spec, observers=[observe], **kw), set(topics), events


@pytest.mark.parametrize(("make", "verdict"), [
    (short, "safe"),  # with its coverage
    (lambda: short().model_copy(update={"safety_clearance": 0.2}), "clearance-violated"),
    (hit_carrier, "collision"),  # the flight stops at the first state in contact
])
def test_a_flight_nobody_watches_ends_as_the_watched_one(make, verdict):
    spec = make()
    watched, topics, events = flown(spec)
    quiet, quiet_topics, quiet_events = flown(spec, streams=False)
    assert watched.summary.verdict == verdict
    same(quiet.summary, watched.summary)  # steps, states, drift, clearance, coverage, failure
    assert quiet_events == events  # accepted, planned, running and the outcome
    assert STREAMS <= topics and not quiet_topics & STREAMS
    assert {"spec", "plan", "verdict", "summary"} <= quiet_topics
    assert quiet.trace is None
    if verdict == "collision":
        assert watched.summary.status == "failed" and watched.summary.failure.reason == "collision"
        assert quiet.summary.states < spec.trajectory[0].duration * spec.state_rate_hz


@pytest.mark.parametrize("make", [short, turned_then_restabilized])  # the chaser, with wheels
def test_the_configurations_are_the_states_numbers(make):
    """What the check reads of an unwatched flight: each state's seq, time and Pinocchio q
    (base position, quaternion x y z w, the arm's joints: the wheels' rotors carry no shape)."""
    from services.kinematics import Simulation
    from services.planner import plan_mission

    robot, plan = plan_mission(make())
    states = list(Simulation(plan, robot).states())
    configurations = list(Simulation(plan, robot).configurations())
    assert configurations == [(s.seq, s.t, [*s.base.position, *s.base.quaternion, *s.q]) for s in states]
    assert len(configurations) == len(states) > 1 and len(configurations[0][2]) == 7 + robot.n


def test_a_coverage_not_asked_for_is_not_computed_and_says_so():
    spec = short()
    assert spec.coverage is not None
    computed, topics, _ = flown(spec, streams=False)
    skipped, skipped_topics, _ = flown(spec, streams=False, skip_coverage="not asked")
    watched, _, _ = flown(spec, skip_coverage="not asked")
    assert computed.summary.coverage.verdict == "not-covered" and computed.summary.coverage.sensor_samples > 0
    assert "coverage" in topics and "coverage" not in skipped_topics
    c = skipped.summary.coverage
    assert (c.verdict, c.detail, c.sensor_samples) == ("unchecked", "not computed: not asked", 0)
    same(skipped.summary, watched.summary)
    # Everything else is the same flight.
    same(skipped.summary.model_copy(update={"coverage": None}),
         computed.summary.model_copy(update={"coverage": None}))


def test_record_defaults_to_failed_and_a_bad_value_is_named(tmp_path):
    assert SweepSpec.model_validate({"id": "s", "mission": "paper-circle", "runs": 1}).record == "failed"
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"id": "s", "mission": str(PAPER), "runs": 1, "record": "some"}))
    with pytest.raises(MissionFileError) as err:
        load_sweep(f)
    assert "record: Input should be 'all', 'failed' or 'none'" in str(err.value)

    from services.api.routes_sweeps import read_sweep
    from services.api.submission import SubmissionError

    with pytest.raises(SubmissionError) as api_err:
        read_sweep({"id": "api", "mission": "paper-circle", "runs": 1, "record": True})
    assert api_err.value.errors[0].field == "record"


def grid_runs(record: str) -> list:
    """Two runs of the short paper mission: a 2 cm margin (safe: it passes) and a 20 cm one
    (clearance-violated: it does not)."""
    mission = short().model_dump(mode="json", exclude_none=True)
    spec = SweepSpec.model_validate({
        "id": "rec", "mission": mission, "record": record,
        "dispersions": [{"path": "safety_clearance", "distribution": "grid", "values": [0.02, 0.2]}]})
    return expand(spec, mission, f"rec-{record}")


def recorded_summary(path: str) -> tuple[MissionSummary, int]:
    messages, _ = read_all(path)
    states = sum(1 for m in messages if m.topic.endswith("/state"))
    summary = next(decode(MissionSummary, m.data) for m in messages if m.topic.endswith("/summary"))
    return summary, states


@pytest.mark.parametrize(("record", "written"), [("none", []), ("failed", [1]), ("all", [0, 1])])
def test_each_run_is_recorded_as_the_sweep_asks_and_its_summary_kept(tmp_path, record, written):
    out = tmp_path / record
    runs = grid_runs(record)
    results = [execute(r.spec.model_dump_json(), str(out), False, record, ("safe",)) for r in runs]
    ended = [outcome(r, x)[0] for r, x in zip(runs, results, strict=True)]
    assert [r.verdict for r in ended] == ["safe", "clearance-violated"]
    assert [r.passed for r in ended] == [True, False]
    for r, x in zip(ended, results, strict=True):
        # Every run's summary and verdict are kept, recorded or not; its coverage not asked for.
        assert r.summary is not None and r.summary.states > 0 and r.min_clearance is not None
        assert r.summary.coverage.verdict == "unchecked"
        assert r.summary.coverage.detail == f"not computed: {COVERAGE_NOT_ASKED}"
        assert [e.kind for e in outcome(r, x)[1]] == ["accepted", "planned", "running", "completed"]
    assert [r.index for r in ended if r.recording is not None] == written
    files = sorted(p.name for p in out.iterdir()) if out.exists() else []
    assert files == sorted(f"{ended[i].mission_id}{ext}" for i in written for ext in (".csv", ".mcap"))
    for i in written:
        verify(ended[i].recording)
        summary, states = recorded_summary(ended[i].recording)
        same(summary, ended[i].summary)  # the run's summary is its recording's
        assert states == ended[i].summary.states
        rows = (out / f"{ended[i].mission_id}.csv").read_text().splitlines()
        assert len(rows) == 1 + states  # the text log's header and a row a state
    report = build("rec", ended, record=record)
    assert (report.record, report.recorded) == (record, len(written))
    assert describe_recordings(report).startswith(f"recordings: {len(written)} of 2 runs (record: {record}")


def test_a_run_recorded_again_is_the_flight_it_was(tmp_path):
    """`failed` flies a run that did not pass again, recorded: the same flight, state for state
    (its first recorded state is the run's own start)."""
    [_, violated] = grid_runs("failed")
    lean = run_mission(violated.spec, streams=False, skip_coverage=COVERAGE_NOT_ASKED)
    x = execute(violated.spec.model_dump_json(), str(tmp_path), False, "failed", ("safe",))
    same(MissionSummary.model_validate_json(x["summary"]), lean.summary)
    messages, _ = read_all(x["recording"])
    first = next(decode(RobotState, m.data) for m in messages if m.topic.endswith("/state"))
    assert first.seq == 0 and first.mission_id == violated.mission_id


def test_the_command_takes_the_run_count_and_record_naming_a_bad_one(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("FLYALONG_DATA", str(tmp_path / "var"))
    assert main(["sweep", str(PRESET), "--dry-run", "--runs", "3", "--record", "none"]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == "3 runs (dry run: nothing stored, nothing run)"
    assert main(["sweep", str(PRESET), "--dry-run", "--runs", "0"]) == 2
    assert "--runs: Input should be greater than or equal to 1" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        main(["sweep", str(PRESET), "--dry-run", "--record", "some"])
    assert exit_.value.code == 2
    assert "--record: invalid choice: 'some'" in capsys.readouterr().err
