"""Several instances of each live service on one bus (issue 14): every mission handled once
by each service, the load spread as rendezvous hashing says, and a kinematics instance killed
while it flies two missions (one ends `service-lost` within 2 s, one with `retries: 1` is
flown again from the start elsewhere and completes). Real processes, real Zenoh on loopback."""

from __future__ import annotations

import json
import os
import signal
import time
from collections import Counter, defaultdict
from pathlib import Path

import pytest

from services.bus import Liveliness, Received
from services.bus.assign import owner
from services.messages import MissionEvent, MissionSpec, MissionSummary, decode, encode, messages_of
from services.recorder.reading import read_all
from services.simulate import run_mission
from tests.support.missions import short_paper
from tests.support.system import Running, System, scratch
from tests.support.waits import linked, until

pytestmark = pytest.mark.system

# Extra instances beside the one of each that `flyalong up` runs: 3 kinematics, 2 of the rest.
EXTRA = ("kinematics", "kinematics", "planner", "collision", "recorder")
RTF = float("inf")  # paced by the collision check (each state waits for its Clearance)


class Multi:
    def __init__(self) -> None:
        self.system = System(only=("planner", "kinematics", "monitor", "collision", "recorder"))
        self.system.start()
        self.recordings = [self.system.recordings]
        self.extra: list[tuple[str, Running]] = []
        for name in EXTRA:
            env = dict(self.system.env)
            if name == "recorder":  # each recorder its own directory: a file per mission in all
                env["FLYALONG_RECORDINGS"] = scratch("flyalong-rec2-", self)
                self.recordings.append(Path(env["FLYALONG_RECORDINGS"]))
            self.extra.append((name, Running(self.system.cli("service", name), env)))

    def instances(self, bus, service: str, count: int) -> list[str]:
        box = bus.watch_services(service=service)
        live: set[str] = set()

        def enough() -> bool:
            while (item := box.get(timeout=0.1)) is not None:
                if isinstance(item, Liveliness):
                    (live.add if item.alive else live.discard)(item.instance)
            return len(live) == count

        until(enough, 30, f"{count} {service} instances")
        return sorted(live)

    def output(self) -> str:
        return "\n".join([self.system.read_output()[-6000:]]
                         + [f"--- {n}:\n{p.out.text()[-3000:]}" for n, p in self.extra])

    def stop(self) -> None:
        for _, proc in self.extra:
            proc.stop()
        self.system.stop()


@pytest.fixture(scope="module")
def multi():
    m = Multi()
    yield m
    m.stop()


@pytest.fixture(scope="module")
def short(paper_spec) -> MissionSpec:
    return short_paper(paper_spec).model_copy(update={"realtime_factor": RTF})


def ids_spread(kinematics: list[str], count: int, salt: str, at_least: int) -> list[str]:
    """Mission ids such that each kinematics instance owns at least `at_least` of them by the
    services' own hashing (the test then checks that the services did as it says)."""
    for n in range(1000):
        ids = [f"{salt}-{n}-{i}" for i in range(count)]
        load = Counter(owner(m, kinematics) for m in ids)
        if len(load) == len(kinematics) and min(load.values()) >= at_least:
            return ids
    raise AssertionError("no spread found")


class Heard:
    """Every message of every mission, counted per mission and topic; events kept."""

    def __init__(self, bus) -> None:
        self.box = bus.subscribe(bus.keys.all_missions("**"))
        self.keys = bus.keys
        self.counts: dict[str, Counter] = defaultdict(Counter)
        self.events: dict[str, list[MissionEvent]] = defaultdict(list)
        self.times: dict[tuple[str, str], float] = {}  # (mission, kind) -> when first heard

    def take(self) -> None:
        # What has come by now (a steady stream must not keep it here), or the next in 50 ms.
        for _ in range(max(1, self.box.queue.qsize())):
            item = self.box.get(timeout=0.05)
            if not isinstance(item, Received):
                continue
            parsed = self.keys.parse_mission(item.key)
            if parsed is None:
                continue
            mid, topic = parsed
            self.counts[mid][topic] += len(messages_of(topic, item.payload))
            if topic == "events":
                e = decode(MissionEvent, item.payload)
                self.events[mid].append(e)
                self.times.setdefault((mid, e.kind), time.monotonic())

    def ended(self, mid: str) -> MissionEvent | None:
        return next((e for e in self.events[mid] if e.terminal), None)

    def wait_all(self, ids: list[str], timeout: float) -> None:
        def done() -> bool:
            self.take()
            return all(self.ended(m) is not None and self.counts[m]["summary"] >= 1
                       for m in ids if self.ended(m) is None or self.ended(m).kind == "completed")

        until(done, timeout, "every mission to end")
        time.sleep(1.0)  # late duplicates, if any, would come now
        self.take()


def recordings_of(dirs: list[Path], mid: str) -> list[Path]:
    """The recordings of mission `mid` (named <id>-<date>-<time>.mcap)."""
    return [p for d in dirs for p in d.rglob(f"{mid}-2*.mcap")
            if p.name[len(mid) + 1:len(mid) + 9].isdigit()]


def test_twelve_missions_three_kinematics_each_handled_once(multi, short):
    expected = run_mission(short.model_copy(update={"realtime_factor": float("inf")})).summary
    assert expected.status == "completed"
    with multi.system.bus() as bus:
        kin = multi.instances(bus, "kinematics", 3)
        for service in ("planner", "collision", "recorder"):
            multi.instances(bus, service, 2)
        linked(bus, ["planner", "kinematics", "collision", "recorder", "monitor"])
        heard = Heard(bus)
        ids = ids_spread(kin, 12, "twelve", at_least=3)
        for mid in ids:
            bus.put(bus.keys.mission(mid, "spec"), encode(short.model_copy(update={"id": mid})))
        heard.wait_all(ids, 120)
    flew = Counter()
    waits = 0
    for mid in ids:
        end = heard.ended(mid)
        c = heard.counts[mid]
        assert c["state"] == expected.states, (mid, c)
        # Checked once: one Clearance per state. However loaded the machine, a check that is
        # behind holds the flight back (the gate's back-pressure) instead of leaving it unchecked.
        assert (end.kind, end.verdict) == ("completed", "safe"), (mid, end)
        assert c["clearance"] == expected.states, (mid, c)
        assert (c["plan"], c["summary"], c["verdict"]) == (1, 1, 1), (mid, c)
        running = [e for e in heard.events[mid] if e.kind == "running"]
        # Flown once (one flight's start: the later `running` events tell what it waits for),
        # by the instance rendezvous hashing names.
        assert [e.activity for e in running[:1]] == ["flying"] and running[0].sim_time == 0.0, running
        assert {e.service for e in running} == {f"kinematics/{owner(mid, kin)}"}, (mid, running)
        assert all(e.activity in ("flying", "waiting-for-check", "waiting-for-verdict") for e in running)
        waits += sum(e.activity == "waiting-for-check" for e in running)
        flew[running[0].service] += 1
        claims = Counter(e.service.split("/")[0] for e in heard.events[mid] if e.kind == "claimed")
        assert claims == {"planner": 1, "kinematics": 1, "collision": 1, "recorder": 1}, (mid, claims)
        accepted = [e for e in heard.events[mid] if e.kind == "accepted"]
        assert len({e.service for e in accepted}) == 1, accepted
    until(lambda: all(len(recordings_of(multi.recordings, m)) == 1 for m in ids), 20,
          "one recording per mission")
    print(f"\n{len(ids)} missions, {expected.states} states each ({waits} waits for the check "
          f"of more than a second told); flown per instance: "
          f"{sorted(flew.values())}; recorded per recorder: "
          f"{[sum(1 for m in ids if recordings_of([d], m)) for d in multi.recordings]}")
    assert len(flew) == 3 and min(flew.values()) >= 2, flew
    assert all(any(recordings_of([d], m) for m in ids) for d in multi.recordings)


def test_kill_9_of_a_kinematics_instance_flying_two_of_six(multi, short):
    extra_kin = [proc for name, proc in multi.extra if name == "kinematics"]
    victim_proc = extra_kin[0]
    with multi.system.bus() as bus:
        kin = multi.instances(bus, "kinematics", 3)
        victim = next(i for i in kin if i.endswith(f"-{victim_proc.proc.pid}"))
        for n in range(1000):  # six missions, two of them the victim's
            ids = [f"six-{n}-{i}" for i in range(6)]
            mine = [m for m in ids if owner(m, kin) == victim]
            if len(mine) == 2:
                break
        lost, retried = mine
        linked(bus, ["planner", "kinematics", "collision", "recorder", "monitor"])
        heard = Heard(bus)
        slow = short.model_copy(update={"realtime_factor": 2.0})  # ~12 s: flying at the kill
        for mid in ids:
            spec = slow.model_copy(update={"id": mid, "retries": 1 if mid == retried else 0})
            bus.put(bus.keys.mission(mid, "spec"), encode(spec))

        def both_flying() -> bool:
            heard.take()
            return all(heard.counts[m]["state"] >= 50 for m in mine)

        until(both_flying, 60, "the victim's two missions to be flying")
        os.kill(victim_proc.proc.pid, signal.SIGKILL)
        killed = time.monotonic()
        heard.wait_all(ids, 120)
    end = heard.ended(lost)
    if end.kind != "failed":
        Path("/tmp/multi-debug.txt").write_text(f"{victim} {kin} {mine}\n" + "\n".join(
            f"{m} {heard.counts[m]} {heard.events[m]}" for m in ids) + multi.output())
    assert (end.kind, end.reason, end.verdict) == ("failed", "service-lost", "unchecked"), end
    assert victim in end.detail
    to_lost = heard.times[(lost, "failed")] - killed
    assert to_lost < 2.0, to_lost
    # The retried one: claimed again (attempt 2 of 2) by another instance, flown from its start.
    end = heard.ended(retried)
    assert (end.kind, end.verdict) == ("completed", "safe"), end
    attempts = [(e.service, e.attempt, e.attempts) for e in heard.events[retried]
                if e.kind == "claimed" and e.service.startswith("kinematics/")]
    assert attempts[0] == (f"kinematics/{victim}", 1, 2)
    assert attempts[1][1:] == (2, 2) and attempts[1][0] != f"kinematics/{victim}", attempts
    assert attempts[1][0] == f"kinematics/{owner(retried, set(kin) - {victim})}"
    assert heard.counts[retried]["summary"] == 1
    # Its recording holds the attempt that finished, every state once; attempt 1's apart.
    state_key = heard.keys.mission(retried, "state")

    def recordings_closed():
        found = recordings_of(multi.recordings, retried)
        final = [p for p in found if ".attempt" not in p.name]
        apart = [p for p in found if p.name.endswith(".attempt1.mcap")]
        return len(final) == 1 and len(apart) == 1 and read_all(final[0])[1].footer and (final[0], apart[0])

    final, apart = until(recordings_closed, 30, "the retried mission's recordings closed")
    messages, info = read_all(final)
    seqs = [json.loads(m.data)["seq"] for m in messages if m.topic == state_key]
    summary = next(decode(MissionSummary, m.data) for m in messages
                   if m.topic == heard.keys.mission(retried, "summary"))
    # Attempt 2's states from its start, each once: seq (the control step) only ever grows.
    assert seqs[0] == 0 and all(b > a for a, b in zip(seqs, seqs[1:], strict=False)), seqs[:50]
    assert len(seqs) == summary.states
    assert info.meta("flyalong.result")["attempt"] == "2"
    assert info.meta("flyalong.result")["earlier_attempts"] == apart.name
    assert read_all(apart)[1].meta("flyalong.result")["superseded_by_attempt"] == "2"
    for mid in set(ids) - {lost, retried}:
        end = heard.ended(mid)
        assert (end.kind, end.verdict) == ("completed", "safe"), (mid, end)
    print(f"\nservice-lost {to_lost:.2f} s after the kill; the retry completed "
          f"{heard.times[(retried, 'completed')] - killed:.2f} s after it")
