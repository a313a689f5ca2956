"""Sweeps on a real Ray instance (started once for the module, 2 CPUs): the dispersed values
reach the simulation, timeouts and retries, the failed subset run again, the API's /sweeps
on the same Ray cluster (RAY_ADDRESS), and the runs on a real Zenoh bus."""

from __future__ import annotations

import math
import time
from types import SimpleNamespace

import numpy as np
import pytest
import yaml

from services.api.store import Store
from services.api.sweeps import SweepBook, plan_sweep
from services.bus import Bus, load_config
from services.cli import main
from services.messages import MissionSummary, RobotState, decode, load_mission
from services.recorder.reading import read_all
from services.sweep.loading import load_sweep
from tests.support.api_process import ApiProcess
from tests.support.missions import short_paper
from tests.support.paths import PAPER
from tests.support.system import free_port
from tests.support.waits import until

pytestmark = pytest.mark.system  # Ray starts processes; one test opens a Zenoh bus


@pytest.fixture(scope="module")
def ray_local():
    """One local Ray instance for the module; its workers see this bus configuration (a Ray
    worker takes the environment of the process that started Ray)."""
    import ray

    from services.sweep.executor import ensure_ray

    port = free_port()
    mp = pytest.MonkeyPatch()
    mp.delenv("RAY_ADDRESS", raising=False)
    mp.setenv("FLYALONG_PREFIX", f"sweep-test-{port}")
    mp.setenv("FLYALONG_ZENOH_CONNECT", f"tcp/127.0.0.1:{port}")
    ensure_ray(2)
    yield SimpleNamespace(port=port, prefix=f"sweep-test-{port}",
                          address=ray.get_runtime_context().gcs_address)
    ray.shutdown()
    mp.undo()


def short_doc() -> dict:
    """A short paper mission (about 25 s simulated at 250 Hz): a run takes a second or two."""
    spec = short_paper(load_mission(PAPER), rate_hz=250.0)
    doc = spec.model_dump(mode="json", exclude_none=True)
    doc["state_rate_hz"] = 25.0
    return doc


def sweep_file(tmp_path, name: str, runs: int | None, *dispersions: dict, **kw) -> str:
    f = tmp_path / f"{name}.yaml"
    f.write_text(yaml.safe_dump({"id": name, "mission": short_doc(), "runs": runs, "seed": 11,
                                 "dispersions": list(dispersions), **kw}))
    return str(f)


@pytest.fixture
def places(tmp_path, monkeypatch):
    monkeypatch.setenv("FLYALONG_DATA", str(tmp_path / "var"))
    monkeypatch.setenv("FLYALONG_RECORDINGS", str(tmp_path / "recordings"))
    store = Store(f"sqlite:///{tmp_path / 'var' / 'flyalong.db'}")
    yield SimpleNamespace(book=SweepBook(store), store=store, tmp=tmp_path)
    store.close()


def first_state(recording: str) -> RobotState:
    messages, _ = read_all(recording)
    return next(decode(RobotState, m.data) for m in messages if m.topic.endswith("/state"))


def joints(i: int) -> dict:
    return {"path": f"initial.joints_deg[{i}]", "distribution": "uniform", "low": -2, "high": 2}


def test_every_run_flies_with_its_own_dispersed_values(ray_local, places, capsys):
    """Basilisk's Monte Carlo once ran every run with the base values: here each run's first
    recorded state must be its own dispersed joints, and moving the target must move the
    clearance the collision check measured."""
    f = sweep_file(places.tmp, "disp", 4, joints(0), joints(1), joints(4), record="all")
    assert main(["sweep", f, "--no-bus", "--quiet", "--id", "disp-1"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert out[-1] == "pass rate 100.0% (4/4 runs completed and safe)"
    runs = places.book.runs("disp-1")
    # Stored as planned: the same file and seed give these very specs.
    assert [r.spec for r in runs] == [r.spec for r in plan_sweep(*load_sweep(f), "disp-1")[1]]
    firsts = []
    for r in runs:
        assert r.status == "completed" and r.verdict == "safe" and r.passed and r.attempts == 1
        q0 = np.asarray(first_state(r.recording).q)
        want = np.radians(r.spec.initial.joints_deg)
        assert np.allclose(q0, want, atol=1e-9), (r.index, q0, want)
        for i in (0, 1, 4):
            assert math.isclose(math.degrees(q0[i]), r.values[f"initial.joints_deg[{i}]"], abs_tol=1e-7)
        firsts.append(q0)
        m = places.store.get(r.mission_id)  # the run is a mission of the database too
        assert m.origin == "sweep" and m.status == "completed" and m.summary is not None
    assert len({tuple(np.round(q, 9)) for q in firsts}) == 4  # and they differ from run to run
    row = places.book.get("disp-1")
    assert row.status == "done" and row.report["pass_rate"] == 1.0
    assert (places.tmp / "recordings" / "sweeps" / "disp-1" / "report.png").is_file()
    assert main(["sweep", "--rerun-failed", "disp-1", "--dry-run"]) == 0
    assert capsys.readouterr().out.strip().endswith("0 runs of disp-1 to run again (dry run: nothing run)")

    # The target 1 cm higher (along the world z; its inspected face is tilted by 30 deg): the
    # probe's closest approach shrinks by about cos(30 deg) cm.
    up = {"path": "target.pose.position[2]", "distribution": "grid", "values": [0.0, 0.01], "mode": "offset"}
    f = sweep_file(places.tmp, "target", None, up)
    assert main(["sweep", f, "--no-bus", "--quiet", "--id", "target-1"]) == 0
    low, high = places.book.runs("target-1")
    dz = high.values["target.pose.position[2]"] - low.values["target.pose.position[2]"]
    assert dz == pytest.approx(0.01)
    assert 0.005 < low.min_clearance - high.min_clearance < 0.0101, (low.min_clearance, high.min_clearance)


def test_only_the_runs_that_did_not_pass_are_recorded_and_none_with_record_none(ray_local, places,
                                                                                capsys):
    """`record: failed` (the default) on Ray: of a 2 cm and a 20 cm margin, the second run is
    clearance-violated and alone has its recording (and its mission's artifact); both keep
    their summary and verdict. `--record none` writes none, the report beside them only."""
    margins = {"path": "safety_clearance", "distribution": "grid", "values": [0.02, 0.2]}
    f = sweep_file(places.tmp, "margin", None, margins)
    assert main(["sweep", f, "--no-bus", "--quiet", "--id", "margin-1"]) == 0
    out = capsys.readouterr().out
    assert "recordings: 1 of 2 runs (record: failed, the runs that did not pass)" in out
    safe, violated = places.book.runs("margin-1")
    assert (safe.verdict, safe.passed, safe.recording) == ("safe", True, None)
    assert (violated.verdict, violated.passed) == ("clearance-violated", False)
    for r in (safe, violated):  # the outcome stored, recorded or not
        assert r.summary is not None and r.summary.states > 0 and r.min_clearance is not None
        assert places.store.get(r.mission_id).summary is not None
    summary = next(decode(MissionSummary, m.data) for m in read_all(violated.recording)[0]
                   if m.topic.endswith("/summary"))
    assert summary.verdict == "clearance-violated" and summary.states == violated.summary.states
    assert np.allclose(first_state(violated.recording).q, np.radians(violated.spec.initial.joints_deg))
    assert set(places.store.artifacts(violated.mission_id)) == {"recording", "states.csv"}
    assert places.store.artifacts(safe.mission_id) == {}
    assert places.book.get("margin-1").report["recorded"] == 1

    assert main(["sweep", f, "--no-bus", "--quiet", "--id", "margin-2", "--record", "none"]) == 0
    assert "recordings: 0 of 2 runs (record: none, none)" in capsys.readouterr().out
    assert [r.verdict for r in places.book.runs("margin-2")] == ["safe", "clearance-violated"]
    assert all(r.recording is None for r in places.book.runs("margin-2"))
    folder = places.tmp / "recordings" / "sweeps" / "margin-2"
    assert sorted(p.name for p in folder.iterdir()) == ["report.json", "report.png"]


def test_a_run_that_times_out_is_retried_then_the_failed_subset_runs_again(ray_local, places, capsys):
    f = sweep_file(places.tmp, "slow", 2, joints(2), timeout=0.05, retries=1)
    assert main(["sweep", f, "--no-bus", "--quiet", "--id", "slow-1"]) == 1
    captured = capsys.readouterr()
    assert captured.out.strip().splitlines()[-1] == "pass rate 0.0% (0/2 runs completed and safe)"
    assert "flyalong sweep --rerun-failed slow-1" in captured.err
    for r in places.book.runs("slow-1"):
        assert (r.status, r.reason, r.attempts, r.passed) == ("error", "timeout", 2, False)
        assert "timed out after 0.05 s (attempt 2 of 2)" in r.detail
        m = places.store.get(r.mission_id)  # its mission ended too: never left running
        assert (m.status, m.reason, m.verdict) == ("failed", "internal", "unchecked")
        assert "sweep run not executed (timeout)" in m.detail
    assert main(["sweep", "--rerun-failed", "slow-1", "--no-bus", "--quiet", "--timeout", "300"]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last == "pass rate 100.0% (2/2 runs completed and safe)"
    assert [(r.status, r.attempts) for r in places.book.runs("slow-1")] == [("completed", 3)] * 2
    for r in places.book.runs("slow-1"):  # and its mission is the new flight's
        assert places.store.get(r.mission_id).status == "completed"


def test_each_run_is_on_the_bus_as_a_mission_that_no_service_flies_again(ray_local, places, capsys):
    # Before the API's test: a worker that found no bus looks again only 30 s later.
    config = load_config()  # the module's prefix and port: where the Ray workers publish
    with Bus(config.seed()) as bus:
        bus.token("recorder", "test")  # someone listens: the workers publish
        missions = bus.subscribe(bus.keys.all_missions("**"))
        replays = bus.subscribe(f"{bus.keys.prefix}/replays/**")
        f = sweep_file(places.tmp, "bus", 1, joints(5))
        assert main(["sweep", f, "--quiet", "--id", "bus-1"]) == 0
        run = places.book.runs("bus-1")[0]
        time.sleep(0.5)  # what is in flight on loopback
        heard: dict[str, int] = {}
        while (item := missions.get(timeout=0)) is not None:
            topic = item.key.rsplit("/", 1)[-1]
            assert item.key.split("/")[-2] == run.mission_id
            heard[topic] = heard.get(topic, 0) + 1
        aside = set()
        while (item := replays.get(timeout=0)) is not None:
            aside.add(item.key.rsplit("/", 1)[-1])
    assert aside == {"spec", "plan"}  # where no planner or kinematics acts on them
    assert "spec" not in heard and "plan" not in heard
    # Not recorded (it passed): flown for its outcome, no state built to publish.
    assert run.passed and run.recording is None and run.summary.states > 0
    assert "state" not in heard and "clearance" not in heard
    assert heard["summary"] == 1 and heard["verdict"] == 1
    assert heard["events"] >= 4  # accepted, planned, running, completed


def test_the_api_runs_a_sweep_on_the_ray_cluster_it_joins(ray_local, tmp_path):
    api = ApiProcess(f"sqlite:///{tmp_path / 'api.db'}", RAY_ADDRESS=ray_local.address).start()
    try:
        with api.client() as http:
            bad = http.post("/sweeps", json={"id": "api", "mission": "paper-circle", "runs": 2,
                                             "dispersions": [{**joints(0), "path": "initial.joints[0]"}]})
            assert bad.status_code == 422, bad.text
            assert bad.json()["errors"][0]["field"] == "dispersions[0].path"
            assert "initial.joints: no such field" in bad.json()["errors"][0]["message"]
            r = http.post("/sweeps", content=yaml.safe_dump(
                {"id": "api", "mission": short_doc(), "runs": 2, "seed": 5, "dispersions": [joints(3)],
                 "record": "all"}),
                headers={"Content-Type": "application/yaml"})
            assert r.status_code == 202, r.text
            sweep_id = r.json()["id"]
            assert r.headers["location"] == f"/sweeps/{sweep_id}"
            assert [run["status"] for run in r.json()["items"]] == ["pending", "pending"]  # stored first
            done = until(lambda: (s := http.get(f"/sweeps/{sweep_id}").json())["status"] == "done" and s,
                         timeout=120, what="the sweep done")
            assert done["report"]["pass_rate"] == 1.0 and done["progress"] == {"completed": 2}
            assert (done["report"]["record"], done["report"]["recorded"]) == ("all", 2)
            assert all(run["recording"].endswith(f"{run['mission_id']}.mcap") for run in done["items"])
            first = done["items"][0]
            assert first["values"]["initial.joints_deg[3]"] == first["spec"]["initial"]["joints_deg"][3]
            m = http.get(f"/missions/{first['mission_id']}").json()
            assert (m["origin"], m["status"], m["verdict"]) == ("sweep", "completed", "safe")
            assert [s["id"] for s in http.get("/sweeps").json()["items"]] == [sweep_id]
            png = http.get(f"/sweeps/{sweep_id}/report.png")
            assert png.status_code == 200 and png.content.startswith(b"\x89PNG")
            assert http.get(f"/missions/{first['mission_id']}/recording").status_code == 200
    finally:
        api.stop()
