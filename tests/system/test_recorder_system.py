"""The recorder with real processes and real Zenoh sessions on loopback: `flyalong up` (which
runs a recorder), recorders of our own to kill, fill up and stop, an independent subscriber
as the witness of what the bus carried, `flyalong recover` and `flyalong replay`."""

from __future__ import annotations

import csv
import json
import os
import re
import shutil
import signal
import subprocess
import time
from collections import defaultdict
from pathlib import Path

import pytest
import yaml

from services.bus import Bus, BusConfig, Liveliness
from services.bus.assign import owner
from services.client import wait_for_services
from services.messages import TERMINAL, Keys, MissionSpec, MissionSummary, RobotState
from services.recorder import csv_row
from services.recorder.reading import read_all, verify
from services.recorder.recover import recover
from services.recorder.schemas import FOXGLOVE_CHANNELS, MODELS
from services.recorder.service import RecorderService
from tests.support.foxglove_decode import decode, without_stamps
from tests.support.foxglove_node import load_in_foxglove
from tests.support.missions import record_mission, short_paper
from tests.support.system import ROOT, System, free_port, one_per_message, small_disk_at, stop_process
from tests.support.waits import drain, linked, until

pytestmark = pytest.mark.system


@pytest.fixture(scope="module")
def system(tmp_path_factory):
    s = System()
    s.env["FLYALONG_RECORDINGS"] = str(tmp_path_factory.mktemp("recordings"))
    s.start()
    yield s
    s.stop()


def recordings(system: System) -> Path:
    return Path(system.env["FLYALONG_RECORDINGS"])


def mission(tmp_path: Path, spec: MissionSpec, mission_id: str, **update) -> tuple[MissionSpec, Path]:
    spec = MissionSpec.model_validate({**spec.model_dump(exclude_none=True), "id": mission_id, **update})
    p = tmp_path / f"{mission_id}.yaml"
    p.write_text(yaml.safe_dump(spec.model_dump(mode="json", exclude_none=True)))
    return spec, p


def files_of(directory: Path, mission_id: str, suffix: str = ".mcap") -> list[Path]:
    """The recorder's files of a mission: <id>-<date>-<time>[-<n>]<suffix>."""
    name = re.compile(rf"{re.escape(mission_id)}-\d{{8}}-\d{{6}}(-\d+)?{re.escape(suffix)}")
    return sorted(p for p in directory.iterdir() if name.fullmatch(p.name))


def finished(directory: Path, mission_id: str, timeout: float = 20.0) -> Path:
    """The mission's recording, once it is finished (its footer written)."""
    def done() -> Path | None:
        for p in files_of(directory, mission_id):
            try:
                verify(p)
                return p
            except Exception:  # noqa: BLE001 - still being written
                pass
        return None

    try:
        return until(done, timeout, f"a finished recording of {mission_id}", poll=0.2)
    except AssertionError as err:
        raise AssertionError(f"{err} in {directory}: {sorted(x.name for x in directory.iterdir())}"
                             ) from None


def witness(bus: Bus, mission_id: str):
    """An independent subscriber to every key of a mission, linked to the services that
    publish them before anything is submitted (so it misses nothing the recorder gets)."""
    inbox = bus.subscribe(bus.keys.one_mission(mission_id))
    linked(bus, ("planner", "kinematics", "monitor", "recorder", "collision"))
    return inbox


def by_key(pairs) -> dict[str, list[bytes]]:
    """Payloads per key, in order. Zenoh orders the messages of one publisher; on the events
    key several services publish, so there the order is per service (two subscribers may see
    the planner's `planned` and the kinematics' `running` the other way round)."""
    out: dict[str, list[bytes]] = defaultdict(list)
    for key, payload in pairs:
        if key.endswith("/events"):
            key = f"{key}#{json.loads(payload)['service']}"
        out[key].append(payload)
    return dict(out)


def bus_messages(path: Path):
    return [m for m in read_all(path)[0] if not m.topic.startswith("/")]


class Recorder:
    """A recorder process of our own (`flyalong service recorder`), up once its token is."""

    def __init__(self, system: System, directory: Path, log: Path) -> None:
        self.log = log
        env = {**system.env, "FLYALONG_RECORDINGS": str(directory)}
        self.out = open(log, "w")
        self.proc = subprocess.Popen(system.cli("service", "recorder"), env=env, cwd=ROOT,
                                     stdout=self.out, stderr=subprocess.STDOUT)
        with system.bus() as bus:
            tokens = bus.watch_services(service="recorder")

            def token() -> Liveliness | bool:
                """Its token once it is alive; True if the process has exited (no use waiting)."""
                item = tokens.get(timeout=0.2)
                if isinstance(item, Liveliness) and item.alive \
                        and item.instance.endswith(f"-{self.proc.pid}"):
                    return item
                return self.proc.poll() is not None

            try:
                up = until(token, 30, f"the recorder (pid {self.proc.pid}) to come up", poll=0)
            except AssertionError as err:
                raise AssertionError(f"{err}:\n{self.text()}") from None
            assert isinstance(up, Liveliness), self.text()  # it exited first
            self.instance = up.instance
        # Its token, declared once it subscribed, has spread: the peers that publish missions
        # link to it by the same gossip, done before a submit (a new process) is even started.

    def own(self, system: System, base: str) -> str:
        """A mission id this recorder records (each mission is one recorder's: `flyalong up`
        runs one beside it), by the recorders' own rendezvous hashing."""
        def recorders() -> set[str] | None:
            live = {i for _, i in bus.alive("recorder")}
            return live if self.instance in live and len(live) > 1 else None

        try:
            with system.bus() as bus:
                live = until(recorders, 20, "this recorder and up's on the bus")
        except BaseException:
            self.stop()
            raise
        return next(f"{base}-{n}" for n in range(1000) if owner(f"{base}-{n}", live) == self.instance)

    def text(self) -> str:
        if not self.out.closed:
            self.out.flush()
        return self.log.read_text()

    def stop(self) -> None:
        stop_process(self.proc, timeout=20)
        self.out.close()


def test_up_runs_a_recorder(system):
    with system.bus() as bus:
        assert len(wait_for_services(bus, ("recorder",), timeout=10)["recorder"]) == 1
    # ... which yields the CPU to the services a mission's outcome waits for (it catches up).
    pids = system.pids()
    up = os.getpriority(os.PRIO_PROCESS, system.proc.pid)
    assert os.getpriority(os.PRIO_PROCESS, pids["recorder"]) == min(up + RecorderService.niceness, 19)
    assert os.getpriority(os.PRIO_PROCESS, pids["kinematics"]) == up


def test_live_recording_holds_what_the_bus_carried_and_equals_simulate(system, tmp_path, paper_spec):
    spec, _ = mission(tmp_path, short_paper(paper_spec), "rec-live", realtime_factor=float("inf"))
    with system.bus() as bus:
        inbox = witness(bus, spec.id)
        # From the witness's own session (see test_kill_9_loses_at_most_the_last_second).
        bus.put(bus.keys.mission(spec.id, "spec"), spec)
        path = finished(recordings(system), spec.id, timeout=60)
        seen = one_per_message(drain(inbox))
    got = bus_messages(path)
    # Every message the independent subscriber saw is in the file, in order on its key, but the
    # recorder's word that it has closed the file (which comes after it, naming it).
    ready = [i for i in seen if b'"kind":"artifacts-ready"' in i.payload]
    assert all(path.name.encode() in i.payload for i in ready)
    recorded = by_key((m.topic, m.data) for m in got)
    heard = by_key((i.key, i.payload) for i in seen if i not in ready)
    assert recorded == heard, {k: (len(recorded.get(k, [])), len(heard.get(k, [])),
                                   [m[:80] for m in recorded.get(k, [])], [m[:80] for m in heard.get(k, [])])
                               for k in set(recorded) | set(heard) if recorded.get(k) != heard.get(k)}
    assert verify(path) == len(read_all(path)[0])  # CRCs on
    _, info = read_all(path)
    for ch in info.channels.values():
        parsed = Keys().parse_mission(ch.topic)
        if parsed is not None:
            assert info.schemas[ch.schema_id].name == MODELS[parsed[1]].__name__
    # The CSV: one row per state, the same numbers.
    states = recorded[Keys().mission(spec.id, "state")]
    with open(path.with_suffix(".csv"), newline="") as fh:
        rows = list(csv.reader(fh))
    assert len(rows) == len(states) + 1
    assert rows[1:] == [csv_row(RobotState.model_validate_json(p)) for p in states]

    # `flyalong simulate`'s recording of the same mission: the same file but for wall clocks.
    sim_path = tmp_path / "sim.mcap"
    record_mission(spec, sim_path)
    live_all, live_info = read_all(path)
    sim_all, sim_info = read_all(sim_path)
    layout = {(c.topic, s.name, s.data) for c in live_info.channels.values()
              for s in [live_info.schemas[c.schema_id]]}
    assert layout == {(c.topic, s.name, s.data) for c in sim_info.channels.values()
                      for s in [sim_info.schemas[c.schema_id]]}
    live, sim = by_key((m.topic, m.data) for m in live_all), by_key((m.topic, m.data) for m in sim_all)
    for topic in ("spec", "plan", "state"):
        key = Keys().mission(spec.id, topic)
        assert live[key] == sim[key], topic
    clearance = Keys().mission(spec.id, "clearance")
    if clearance in live:  # when a collision service runs in `flyalong up`
        assert live[clearance] == sim[clearance]
    wall = {"wall_time", "steps_per_second", "collision"}
    [live_summary] = [MissionSummary.model_validate_json(p) for p in live[Keys().mission(spec.id, "summary")]]
    [sim_summary] = [MissionSummary.model_validate_json(p) for p in sim[Keys().mission(spec.id, "summary")]]
    assert live_summary.model_dump(exclude=wall) == sim_summary.model_dump(exclude=wall)
    events = Keys().mission(spec.id, "events")
    kinds = [json.loads(m.data)["kind"] for m in live_all if m.topic == events]
    sim_kinds = iter(json.loads(m.data)["kind"] for m in sim_all if m.topic == events)
    assert all(k in kinds for k in sim_kinds)  # the same events, in the same order (and maybe more)
    for topic, message in FOXGLOVE_CHANNELS.items():
        assert [without_stamps(decode(message, p)) for p in live.get(topic, [])] == \
            [without_stamps(decode(message, p)) for p in sim.get(topic, [])], topic
    assert live["/scene/models"] and live["/tf"]


def test_csv_deleted_mid_mission_comes_back_and_goes_on(system, tmp_path, paper_spec):
    spec, f = mission(tmp_path, short_paper(paper_spec), "rec-csv", realtime_factor=4.0)
    with system.launch("submit", str(f), stop_signal=signal.SIGKILL) as sub:
        def grown() -> Path | None:
            csvs = files_of(recordings(system), spec.id, ".csv")
            return csvs[0] if csvs and len(csvs[0].read_text().splitlines()) > 20 else None

        until(grown, 20, "a text log of more than 20 rows").unlink()
        sub.wait(timeout=30)  # its outcome is not the point here: the recording is
    path = finished(recordings(system), spec.id)
    with open(path.with_suffix(".csv"), newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][0] == "t" and rows[0][-1] == "seq"
    seqs = [int(r[-1]) for r in rows[1:]]
    states = [RobotState.model_validate_json(m.data).seq for m in bus_messages(path)
              if m.topic.endswith("/state")]
    first = states.index(seqs[0])  # the rows before went with the deleted file
    assert first > 0 and seqs == states[first:]


def test_kill_9_loses_at_most_the_last_second(system, tmp_path, paper_spec):
    rec = Recorder(system, tmp_path / "crash", tmp_path / "recorder.log")
    spec, _ = mission(tmp_path, short_paper(paper_spec), rec.own(system, "rec-crash"),
                      realtime_factor=1.0)
    try:
        with system.bus() as bus:
            inbox = witness(bus, spec.id)
            # The spec from the witness's own session, not a fresh `flyalong submit` process: a
            # new peer's first put can go out before the witness's subscription has reached it
            # (the recorder, which the submitter waits for, had it; the witness missed it).
            bus.put(bus.keys.mission(spec.id, "spec"), spec)
            seen: list[tuple[float, str, bytes]] = []
            first_state: float | None = None

            def states_for_a_while() -> bool:
                """Reads the witness; true once the first state is 3.5 s old."""
                nonlocal first_state
                item = inbox.get(timeout=0.1)
                if item is not None:
                    seen.extend((time.time(), m.key, m.payload) for m in one_per_message([item]))
                    if first_state is None and item.key.endswith("/state"):
                        first_state = time.monotonic()
                return first_state is not None and time.monotonic() - first_state > 3.5

            until(states_for_a_while, 30, f"3.5 s of {spec.id}'s states on the witness", poll=0)
            killed_at = time.time()
            os.kill(rec.proc.pid, signal.SIGKILL)
            assert rec.proc.wait(timeout=10) == -signal.SIGKILL
    finally:
        rec.stop()
    [path] = files_of(tmp_path / "crash", spec.id)
    with pytest.raises(Exception):  # noqa: B017 - cut off: no footer, whatever the error
        verify(path)
    r = system.run("recover", str(path))
    assert r.returncode == 0, r.stderr
    saved = int(r.stdout.split("recovered ")[1].split()[0])
    got = bus_messages(path)
    assert verify(path) and saved >= len(got) > 0
    have = by_key((m.topic, m.data) for m in got)
    sent = by_key((k, p) for _, k, p in seen)
    for key, payloads in have.items():  # in order, nothing invented
        assert payloads == sent[key][: len(payloads)], key
    old = [(k, p) for t, k, p in seen if t < killed_at - 1.0]
    kept = {(m.topic, m.data) for m in got}
    missing = [k for k, p in old if (k, p) not in kept]
    assert len(old) > 100 and not missing, f"{len(missing)} of {len(old)} lost: {missing[:3]}"
    assert any(k.endswith("/state") for k, _ in old)
    newest = max(t for t, k, p in seen if (k, p) in kept)
    lost = sum((k, p) not in kept for t, k, p in seen if t < killed_at)
    print(f"kill -9: kept {len(kept)} messages, the newest received {killed_at - newest:.3f} s "
          f"before the kill; lost {lost} of those received before it")


def test_sigterm_finishes_the_file_with_everything_received(system, tmp_path, paper_spec):
    rec = Recorder(system, tmp_path / "term", tmp_path / "recorder.log")
    spec, _ = mission(tmp_path, short_paper(paper_spec), rec.own(system, "rec-term"),
                      realtime_factor=2.0)
    try:
        with system.bus() as bus:
            inbox = witness(bus, spec.id)
            # The spec from the witness's own session, not a fresh `flyalong submit` process: a
            # new peer's first put can go out before the witness's subscription has reached it
            # (the recorder, which the submitter waits for, had it; the witness missed it).
            bus.put(bus.keys.mission(spec.id, "spec"), spec)
            seen = []
            not_before = time.monotonic() + 3.0

            def enough() -> bool:
                """Reads the witness; true once it has read for 3 s and 50 messages or more."""
                item = inbox.get(timeout=0.1)
                if item is not None:
                    seen.extend((time.time(), m.key, m.payload) for m in one_per_message([item]))
                return time.monotonic() >= not_before and len(seen) >= 50

            until(enough, 30, f"3 s and 50 messages of {spec.id} on the witness", poll=0)
            stopped_at = time.time()
            rec.proc.send_signal(signal.SIGTERM)
            assert rec.proc.wait(timeout=20) == 0, rec.text()
    finally:
        rec.stop()
    [path] = files_of(tmp_path / "term", spec.id)
    assert verify(path) > 0  # finished: footer, summary, CRCs
    kept = {(m.topic, m.data) for m in bus_messages(path)}
    before = [(k, p) for t, k, p in seen if t < stopped_at - 0.1]
    assert before and all(x in kept for x in before)
    _, info = read_all(path)
    assert info.meta("flyalong.result")["status"] == "unfinished"


def withdrawn(system: System, instance: str, out: bool = True) -> None:
    """Until the recorder's withdrawal from the share is on the bus (or gone, `out=False`)."""
    with system.bus() as bus:
        until(lambda: (instance in {i for _, i in bus.withdrawn("recorder")}) == out, 20,
              f"recorder/{instance} {'out of' if out else 'back in'} the share")


def whole(path: Path, heard: list) -> list:
    """The recording holds the whole mission: its spec and plan, every state the bus carried
    (from the first, seq 0, none missing), the summary and the outcome; returns its messages."""
    got = bus_messages(path)
    topics = [m.topic.rsplit("/", 1)[1] for m in got]
    assert topics.count("spec") >= 1 and topics.count("plan") == 1 and topics.count("summary") == 1
    states = [RobotState.model_validate_json(m.data).seq for m in got if m.topic.endswith("/state")]
    sent = [RobotState.model_validate_json(i.payload).seq for i in one_per_message(heard)
            if i.key.endswith("/state")]
    assert states == sent and sent[0] == 0 and len(sent) > 100
    kinds = [json.loads(m.data)["kind"] for m in got if m.topic.endswith("/events")]
    assert [k for k in kinds if k in TERMINAL] == ["completed"], kinds
    return got


def test_a_recorder_that_cannot_write_takes_no_missions_and_the_other_records_them_whole(
        system, tmp_path, paper_spec):
    """Its directory replaced by a file (root ignores permissions, so no chmod): within a probe
    the recorder is out of the share (its withdrawal's token), before it has lost a thing; the
    missions it would have had are recorded whole by `up`'s recorder; once its directory can be
    made again it takes its missions back."""
    where = tmp_path / "mine"
    rec = Recorder(system, where, tmp_path / "recorder.log")
    try:
        ids = [rec.own(system, base) for base in ("rec-before", "rec-out", "rec-back")]
        specs = [mission(tmp_path, short_paper(paper_spec), mid, realtime_factor=float("inf"))[0]
                 for mid in ids]

        def fly(spec: MissionSpec, directory: Path) -> tuple[Path, list]:
            """The mission flown: its finished recording in `directory`, what the bus carried."""
            with system.bus() as bus:
                inbox = witness(bus, spec.id)
                bus.put(bus.keys.mission(spec.id, "spec"), spec)
                path = finished(directory, spec.id, timeout=60)
                return path, drain(inbox)

        whole(*fly(specs[0], where))  # its own, while it can write

        shutil.rmtree(where)
        where.write_text("no longer a directory")  # every write there fails from now on
        withdrawn(system, rec.instance)
        path, heard = fly(specs[1], recordings(system))
        got = whole(path, heard)
        events = [json.loads(m.data) for m in got if m.topic.endswith("/events")]
        assert not [e for e in events if e["kind"] in ("released", "warning")], events
        assert f"recorder/{rec.instance}" not in {e["service"] for e in events}
        assert "handed_over_from" not in read_all(path)[1].meta("flyalong.result")

        where.unlink()  # it can write again: back in, and its missions are its own again
        withdrawn(system, rec.instance, out=False)
        whole(*fly(specs[2], where))
        assert files_of(recordings(system), specs[2].id) == []
        assert rec.proc.poll() is None, rec.text()
    finally:
        rec.stop()
    log = rec.text()
    assert "File exists (errno 17): taking no new missions until it can write again" in log, log
    assert "again: taking missions again" in log, log


# The short mission's recording is ~2.1 MB and its CSV ~1 MB. Its first chunk, the robot's
# meshes (/scene/models), is ~240 KB: at 256 KB whether it fitted beside the CSV's first rows
# was a race, and when it did not, nothing at all was left to recover. 1 MB holds it whole and
# fills a third of the way through the states.
SMALL_DISK = "1m"


@pytest.fixture
def small_disk(tmp_path):
    with small_disk_at(tmp_path / "small", SMALL_DISK) as where:
        yield where


def test_disk_full_mid_mission_hands_the_rest_over_and_what_was_written_is_recoverable(
        system, tmp_path, paper_spec, small_disk):
    """The disk fills in the middle of the mission: its recorder releases it, `up`'s recorder
    takes it over from there (asking the planner for the spec and plan) and its file says from
    whom and since when; the first recorder's file holds the start, made whole by recover."""
    rec = Recorder(system, small_disk, tmp_path / "recorder.log")
    try:
        # At 4x real time (~6 s of flight) the disk fills a third of the way through, while
        # the recorder keeps up with the bus: the rest is still to come when it hands over.
        spec, _ = mission(tmp_path, short_paper(paper_spec), rec.own(system, "rec-full"),
                          realtime_factor=4.0)
        with system.bus() as bus:
            inbox = witness(bus, spec.id)
            bus.put(bus.keys.mission(spec.id, "spec"), spec)
            taken = finished(recordings(system), spec.id, timeout=60)
            heard = drain(inbox)
        assert rec.proc.poll() is None, rec.text()
    finally:
        rec.stop()
    events = [json.loads(i.payload) for i in heard if i.key.endswith("/events")]
    me = f"recorder/{rec.instance}"
    up = {e["service"] for e in events if e["service"].startswith("recorder/")} - {me}
    [released] = [e for e in events if e["kind"] == "released"]
    assert released["service"] == me and released["reason"] == "io", events
    assert "No space left on device" in released["detail"] and "handed over after" in released["detail"]
    assert not [e for e in events if e["kind"] == "warning"], events  # it was taken over
    [other] = up
    claims = [e["service"] for e in events if e["kind"] == "claimed" and e["service"].startswith("recorder/")]
    assert claims == [me, other], claims  # the mission's own recorder, then the one that took over
    assert [e["kind"] for e in events if e["kind"] in TERMINAL] == ["completed"]

    # What the other recorded: from the handover on, every state to the end, and the start the
    # planner kept; its metadata says whence it took over and what it misses.
    got = bus_messages(taken)
    topics = [m.topic.rsplit("/", 1)[1] for m in got]
    assert "spec" in topics and "plan" in topics and "summary" in topics
    assert json.loads(got[0].data)["kind"] == "released"  # its first message: the release
    states = [RobotState.model_validate_json(m.data) for m in got if m.topic.endswith("/state")]
    sent = [RobotState.model_validate_json(i.payload).seq for i in one_per_message(heard)
            if i.key.endswith("/state")]
    assert states and [s.seq for s in states] == sent[sent.index(states[0].seq):]
    assert states[0].seq > 0
    result = read_all(taken)[1].meta("flyalong.result")
    assert result["handed_over_from"] == me and result["handed_over_detail"] == released["detail"]
    assert float(result["handed_over_at"]) == released["wall_time"]
    assert result["gap"] == f"no states before t={states[0].t:.3f} s"
    r = system.run("recordings", str(recordings(system)))
    line = next(x for x in r.stdout.splitlines() if taken.name in x)
    assert f"[handed over from {me}]" in line and "completed" in line

    # What the first recorder wrote before the disk filled is there whole: the spec, the meshes,
    # and the first states in order (every sequence number from 0, time rising), not the end.
    [path] = files_of(small_disk, spec.id)
    r = system.run("recover", str(path), "-o", str(tmp_path / "saved.mcap"))
    assert r.returncode == 0, r.stderr
    assert verify(tmp_path / "saved.mcap") > 0
    messages, _ = read_all(tmp_path / "saved.mcap")
    topics = {m.topic for m in messages}
    # (Once, in a whole run of the suite, the spec was not in it: what to look at next time.)
    why = (f"recovered {len(messages)} messages, the first {[m.topic for m in messages[:6]]}; "
           f"on the disk {sorted((p.name, p.stat().st_size) for p in small_disk.iterdir())}; "
           f"the recorder said:\n{rec.text()}")
    assert Keys().mission(spec.id, "spec") in topics and "/scene/models" in topics, why
    mine = [m for m in messages if m.topic == Keys().mission(spec.id, "state")]
    assert mine and [m.sequence for m in mine] == list(range(len(mine)))
    t = [RobotState.model_validate_json(m.data).t for m in mine]
    assert t == sorted(t) and len(set(t)) == len(t)
    assert Keys().mission(spec.id, "summary") not in topics
    # What the handover cost: the states between the first recorder's last flush and its release.
    print(f"disk full: {len(mine)} states kept by {me}, {len(states)} from seq {states[0].seq} "
          f"by {other}, of {len(sent)}")


@pytest.fixture(scope="module")
def short_recording(tmp_path_factory, paper_spec) -> Path:
    spec = short_paper(paper_spec)
    return record_mission(spec, tmp_path_factory.mktemp("replay") / "short.mcap")


def test_replay_yields_the_same_payloads_to_an_independent_subscriber(tmp_path, short_recording):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    env = {**os.environ, "FLYALONG_ZENOH_CONNECT": endpoint, "PYTHONPATH": str(ROOT)}
    recorded = bus_messages(short_recording)
    with Bus(BusConfig(connect=(endpoint,)).seed()) as bus:
        inbox = bus.subscribe(bus.keys.all_missions("**"))
        r = subprocess.run(System.cli("replay", str(short_recording), "--speed", "inf"), env=env,
                           cwd=ROOT, capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        got = drain(inbox)
        assert by_key((i.key, i.payload) for i in got) == by_key((m.topic, m.data) for m in recorded)
        assert len(got) == len(recorded)
        # At a pace: its log timeline / speed; as another mission id. Timed as they arrive.
        span = (recorded[-1].log_time - recorded[0].log_time) / 1e9
        proc = subprocess.Popen(System.cli("replay", str(short_recording), "--speed", "10", "--id",
                                             "again"), env=env, cwd=ROOT, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        got = []

        def replayed() -> bool:
            """Reads the bus as the replay goes; true once the replay has exited."""
            item = inbox.get(timeout=0.05)
            if item is not None:
                got.append((time.time(), item.key, item.payload))
            return proc.poll() is not None

        until(replayed, 60, "the replay at 10x to end", poll=0)
        got += [(t, i.key, i.payload) for t, i in drain(inbox, stamped=True)]
        assert proc.returncode == 0, proc.stderr.read() if proc.stderr else ""
    assert {k.split("/")[2] for _, k, _ in got} == {"again"}
    assert all(json.loads(p).get("mission_id", "again") == "again" for _, _, p in got)
    took = got[-1][0] - got[0][0]
    assert span / 10 - 0.05 <= took <= span / 10 + 2.0, (took, span)
    states = [RobotState.model_validate_json(p) for _, k, p in got if k.endswith("/state")]
    assert [s.model_copy(update={"mission_id": "paper-short"}) for s in states] == [
        RobotState.model_validate_json(m.data) for m in recorded if m.topic.endswith("/state")]


def test_replay_on_a_live_system_does_not_fly_the_mission_again(system, short_recording):
    n_states = sum(m.topic.endswith("/state") for m in bus_messages(short_recording))
    with system.bus() as bus:
        inbox = bus.subscribe(bus.keys.one_mission("rec-replayed"))
        aside = bus.subscribe(bus.keys.all_replays("**"))
        linked(bus, ("planner", "kinematics", "recorder"))
        r = system.run("replay", str(short_recording), "--speed", "inf", "--id", "rec-replayed")
        assert r.returncode == 0, r.stderr
        assert "not replaying spec on the mission's key: a planner is running" in r.stderr
        assert "not replaying plan on the mission's key: a kinematics is running" in r.stderr
        # The live recorder records the replay like any mission, and finishes it a while after
        # its end: time enough for a planner or kinematics to react, if they did.
        path = finished(recordings(system), "rec-replayed")
        got = drain(inbox)
        beside = drain(aside)
    topics = [i.key.rsplit("/", 1)[1] for i in got]
    assert "spec" not in topics and "plan" not in topics
    # They went where no service acts on them, for the viewer.
    assert sorted(i.key for i in beside) == [bus.keys.replay("rec-replayed", "plan"),
                                               bus.keys.replay("rec-replayed", "spec")]
    assert topics.count("state") == n_states  # the replay's, and nobody flew it again
    assert sum(m.topic.endswith("/state") for m in bus_messages(path)) == n_states


def test_recordings_lists_what_the_recorder_wrote(system):
    r = system.run("recordings", str(recordings(system)))
    assert r.returncode == 0, r.stderr
    assert "rec-live" in r.stdout and "completed" in r.stdout


@pytest.mark.system
def test_every_recording_opens_whole_in_foxglove(system, short_recording, tmp_path):
    """The recorder service's file, its file of a replay (no spec, no plan: the base and the
    probe only), simulate's, and a cut-off file after `flyalong recover`: Foxglove's own
    loading code takes every channel and every message of each (tests/foxglove)."""
    cut = tmp_path / "cut.mcap"
    data = short_recording.read_bytes()
    cut.write_bytes(data[: len(data) * 2 // 3])
    recovered = recover(cut, tmp_path / "recovered.mcap").output
    files = [finished(recordings(system), "rec-live"), finished(recordings(system), "rec-replayed"),
             short_recording, recovered]
    reports = load_in_foxglove(*files)["reports"]
    assert [r["problems"] for r in reports] == [[], [], [], []]
    live, replayed, simulated, _ = reports
    assert live["models"] == simulated["models"] == 8 and replayed["models"] == 0
    assert all(r["file_urls"] == 0 for r in reports)
