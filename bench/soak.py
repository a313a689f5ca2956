"""Soak: `flyalong up` with N missions in flight at all times for a while: every mission must end
(none lost), with the verdict the same mission gets in process (`flyalong simulate`: the gate's
back-pressure means load never makes one `unchecked`), every service must stay the same
process, and its memory must stay flat (at rest after a warm-up round against at rest at the
end).

Prints a table and writes bench/results/soak.json (or --json PATH). Figures, not pass/fail;
the suite runs a short version (tests/system/test_soak.py) and checks its JSON.

    python bench/soak.py [--minutes 30] [--concurrent 50]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from services.bus import Received  # noqa: E402
from services.bus.runner import TRIM_INTERVAL  # noqa: E402
from services.client import wait_for_services  # noqa: E402
from services.messages import (  # noqa: E402
    CollisionSummary,
    MissionEvent,
    MissionSpec,
    MissionSummary,
    decode,
    load_mission,
)
from services.registry import NAMES  # noqa: E402
from services.simulate import run_mission  # noqa: E402
from tests.support.system import System, cpu_seconds  # noqa: E402

PAPER = ROOT / "models" / "missions" / "paper-circle.yaml"


def mission(i: int) -> MissionSpec:
    """A short paper mission (the circle in 16 s, 200 Hz control), flown as fast as it goes."""
    data = load_mission(PAPER).model_dump(exclude_none=True)
    data.update(id=f"soak-{i}", realtime_factor=float("inf"), state_rate_hz=50.0)
    data["control"]["rate_hz"] = 200.0
    for seg, duration in zip(data["trajectory"], (8.0, 16.0, 0.5), strict=True):
        seg["duration"] = duration
    return MissionSpec.model_validate(data)


def finding(c: CollisionSummary) -> dict:
    """What a verdict says, to compare a mission's with the in-process one (bit for bit: the
    states are the same floats, so is the check of each)."""
    return {"verdict": c.verdict, "states_checked": c.states_checked, "min_distance": c.min_distance,
            "min_pair": list(c.min_pair) if c.min_pair else None, "detail": c.detail}


def in_process() -> dict:
    """The soak's mission flown once in this process (services.simulate.run_mission): the
    verdict each of its flights through the bus must give."""
    summary = run_mission(mission(0)).summary
    return {"status": summary.status, **finding(summary.collision)}


def rss_kib(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


# s after the last mission ended before a process's memory is taken as at rest: the recorder
# finishes its files a moment after the ends, then every service trims its heap.
IDLE = TRIM_INTERVAL + 1.5
QUIET_CPU = 0.1  # CPU s in a second below which a process is idle (polling its channels)
QUIET_WAIT = 120.0  # s at most for every process to go idle


class Flights:
    """The soak's missions on one bus: launched, followed by their events, and each
    service's memory sampled every 5 s on the way."""

    def __init__(self, bus, pids: dict[str, int], concurrent: int) -> None:
        self.bus, self.pids, self.concurrent = bus, pids, concurrent
        self.events = bus.subscribe(bus.keys.all_missions("events"))
        bus.subscribe(bus.keys.all_missions("summary"), self.events)
        self.found: dict[str, dict] = {}  # mission -> its summary's status and verdict
        self.started: dict[str, float] = {}
        self.ended: dict[str, str] = {}
        self.timelines: dict[str, list[str]] = {}
        self.rss: dict[str, list[tuple[float, int]]] = {s: [] for s in pids}
        self.t0 = time.monotonic()
        self.launched = 0
        self.next_sample = 0.0

    def fly(self, until: float, refill: bool) -> None:
        """Keep `concurrent` missions in flight until `until` (refill) or launch one round;
        then follow them all to their ends (what has not ended 300 s after `until` is lost)."""
        round_out = False
        while not round_out or time.monotonic() < until or len(self.ended) < len(self.started):
            now = time.monotonic()
            if now > until + 300:
                return
            while (not round_out or refill and now < until) and self.in_flight() < self.concurrent:
                self.launch(now)
            round_out = True
            if now >= self.next_sample:
                for s, pid in self.pids.items():
                    self.rss[s].append((now - self.t0, rss_kib(pid)))
                self.next_sample = now + 5.0
            item = self.events.get(timeout=0.2)
            if isinstance(item, Received):
                if item.key.endswith("/summary"):
                    summary = decode(MissionSummary, item.payload)
                    self.found[summary.mission_id] = {"status": summary.status,
                                                      **finding(summary.collision)}
                else:
                    self.hear(decode(MissionEvent, item.payload))

    def in_flight(self) -> int:
        return len(self.started) - len(self.ended)

    def launch(self, now: float) -> None:
        spec = mission(self.launched)
        self.bus.put(self.bus.keys.mission(spec.id, "spec"), spec)
        self.started[spec.id] = now
        self.launched += 1

    def hear(self, e: MissionEvent) -> None:
        self.timelines.setdefault(e.mission_id, []).append(
            f"{time.monotonic() - self.t0:7.2f} {e.kind} [{e.service}] {e.detail[:60]}")
        if e.terminal and e.mission_id in self.started and e.mission_id not in self.ended:
            self.ended[e.mission_id] = f"{e.kind}/{e.verdict}" + \
                (f" ({e.reason}: {e.detail})" if e.kind != "completed" else "")

    def at_rest(self) -> dict[str, int]:
        """Each process's memory once every one is idle (the recorder and the viewer may still
        be taking in a backlog when the last mission ends: held, not leaked) and has trimmed."""
        deadline = time.monotonic() + QUIET_WAIT
        while time.monotonic() < deadline:
            before = {s: cpu_seconds(pid) for s, pid in self.pids.items()}
            time.sleep(1.0)
            if all(cpu_seconds(pid) - before[s] < QUIET_CPU for s, pid in self.pids.items()):
                break
        time.sleep(IDLE)
        return {s: rss_kib(pid) for s, pid in self.pids.items()}


def soak(minutes: float, concurrent: int) -> dict:
    oracle = in_process()
    result = flown(minutes, concurrent)
    found = result.pop("found")
    differ = {m: f for m, f in found.items() if f != oracle}
    result["in_process"] = oracle
    missing = [m for m in result["ended_ids"] if m not in found]
    result["verdicts"] = {"equal_to_in_process": len(found) - len(differ),
                          "without_summary": len(missing), "differ": differ,
                          "missing": {m: result["timelines"].get(m, []) for m in missing}}
    del result["ended_ids"], result["timelines"]
    return result


def flown(minutes: float, concurrent: int) -> dict:
    """A warm-up round of `concurrent` missions, then `concurrent` in flight at all times for
    `minutes`, then the drain. Memory is compared at rest: once after the warm-up round has
    ended and once at the end (in flight a process holds whatever its queues hold at that
    instant: the recorder's swings by a hundred megabytes with its backlog)."""
    system = System(prefix="soak")
    system.start()
    try:
        with system.bus() as bus:
            seen = wait_for_services(bus, NAMES, timeout=60)
            pids = {s: int(i[0].rsplit("-", 1)[1]) for s, i in seen.items() if s in NAMES}
            flights = Flights(bus, pids, concurrent)
            flights.fly(time.monotonic(), refill=False)  # the warm-up round
            rest_start = flights.at_rest()
            flights.fly(time.monotonic() + minutes * 60, refill=True)
            rest_end = flights.at_rest()
            after = {s: sorted(i) for s, i in wait_for_services(bus, NAMES, timeout=10).items()}
        wall = time.monotonic() - flights.t0
    finally:
        system.stop()
    started, ended, timelines = flights.started, flights.ended, flights.timelines
    restarted = [s for s in pids if after.get(s) != sorted(seen[s])]
    outcomes: dict[str, int] = {}
    for v in ended.values():
        outcomes[v] = outcomes.get(v, 0) + 1
    memory = {s: {"rss_start_kib": rest_start[s], "rss_end_kib": rest_end[s],
                  "rss_max_kib": max([v for _, v in samples] + [rest_end[s]]),
                  "growth_kib": rest_end[s] - rest_start[s],
                  "samples_kib": [v for _, v in samples]} for s, samples in flights.rss.items()}
    return {"minutes": minutes, "concurrent": concurrent, "wall_s": round(wall, 1),
            "missions": len(started), "ended": len(ended), "lost": len(started) - len(ended),
            "outcomes": outcomes, "missions_per_minute": round(len(ended) / (wall / 60), 1),
            "restarted": restarted, "memory": memory,
            "found": {m: f for m, f in flights.found.items() if m in started},
            "ended_ids": list(ended), "timelines": timelines,
            "not_completed": {m: timelines.get(m, []) for m, v in ended.items()
                              if v != "completed/safe"}, "machine": platform.node(),
            "cpus": __import__("os").cpu_count()}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--minutes", type=float, default=30.0)
    p.add_argument("--concurrent", type=int, default=50)
    p.add_argument("--json", type=Path, default=ROOT / "bench" / "results" / "soak.json")
    args = p.parse_args()
    result = soak(args.minutes, args.concurrent)
    print(f"soak: {result['missions']} missions in {result['wall_s']} s, {result['concurrent']} at once: "
          f"{result['ended']} ended, {result['lost']} lost, {result['missions_per_minute']}/min; "
          f"outcomes {result['outcomes']}; restarted {result['restarted'] or 'none'}")
    v = result["verdicts"]
    print(f"verdicts: {v['equal_to_in_process']} equal to the in-process one "
          f"({result['in_process']['verdict']} over {result['in_process']['states_checked']} states), "
          f"{len(v['differ'])} differ, {v['without_summary']} ended without a summary")
    print(f"{'service':<12} {'RSS at rest':>12} {'at the end':>11} {'growth':>10} {'max':>10}  (KiB)")
    for s, m in result["memory"].items():
        print(f"{s:<12} {m['rss_start_kib']:>12} {m['rss_end_kib']:>11} {m['growth_kib']:>10} "
              f"{m['rss_max_kib']:>10}")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
