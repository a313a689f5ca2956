"""Collision checking speed beside the kinematics, in one run: states per second for the full
pair set, the exhaustive check (every pair through coal) beside the compiled broad phase (core,
and decode + check + encode as the service does per state), and the real
collision service, as its own process on Zenoh, fed a 1 kHz state stream: does it keep up,
with what latency and how much of one core.

Prints a table and writes bench/results/collision.json. Figures only, never pass/fail.

    python bench/collision.py [--seconds 8] [--rate 1000]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import statistics
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import zenoh

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from services.bus import Bus, BusConfig  # noqa: E402
from services.client import wait_for_services  # noqa: E402
from services.collision import ClearanceChecker, checker_for  # noqa: E402
from services.collision.checker import configuration_of, configurations_of  # noqa: E402
from services.kinematics import Simulation  # noqa: E402
from services.messages import (  # noqa: E402
    Clearance,
    MissionSpec,
    RobotState,
    decode,  # noqa: E402
    lines,
    load_mission,
)
from services.planner import build_plan  # noqa: E402
from services.robot import load_robot  # noqa: E402
from tests.support.system import free_port  # noqa: E402

MISSION = ROOT / "models" / "missions" / "too-close.yaml"  # has the target: all 70 pairs


def kinematics(spec: MissionSpec, seconds: float) -> tuple[dict, list[RobotState]]:
    """The kinematics streaming a state at every control step (1 kHz) for `seconds`."""
    robot = load_robot(spec.robot, spec.ee_frame)
    plan = build_plan(spec, robot)
    plan = plan.model_copy(update={"duration": seconds})
    sim = Simulation(plan.model_copy(update={"state_rate_hz": spec.control.rate_hz}), robot)
    started = time.perf_counter()
    states = list(sim.states())
    wall = time.perf_counter() - started
    return {"control_hz": spec.control.rate_hz, "steps": sim.steps, "states": len(states),
            "wall_s": wall, "steps_per_s": sim.steps / wall, "states_per_s": len(states) / wall}, states


REPEATS = 3  # each figure the least CPU time of this many runs over the states


def _timed(make, items) -> float:
    """Least CPU time of this thread (docs/performance.md) of `fn(x)` over items, each run
    with a fresh fn = make() (a checker's verdict keeps state)."""
    best = float("inf")
    for _ in range(REPEATS):
        fn = make()
        started = time.thread_time()
        for x in items:
            fn(x)
        best = min(best, time.thread_time() - started)
    return best


def _service_step(c: ClearanceChecker):
    """What the service did per state before it read blocks and wrote lines: decode, check,
    encode (pydantic's way; still its way for a block the compiled reader declines)."""
    return lambda p: c.check(decode(RobotState, p)).model_dump_json().encode()


def _service_block(c: ClearanceChecker, mission_id: str):
    """What the service does per block of states: read it at once, check each, write each
    Clearance's bytes (configurations_of, check_line)."""
    def step(block: bytes) -> list[bytes]:
        configurations = configurations_of(block, mission_id)
        assert configurations is not None
        return [c.check_line(x).line for x in configurations]
    return step


BLOCK = 64  # states a block, as the kinematics' gate sends them


def core(spec: MissionSpec, states: list[RobotState]) -> dict:
    """The exhaustive check (every pair through coal: the oracle) beside the compiled broad
    phase (exact only where it can matter), on the same states in the same run, in turns."""
    robot = load_robot(spec.robot, spec.ee_frame)
    n = len(states)
    out: dict = {"states": n, "repeats": REPEATS}
    payloads = [s.model_dump_json().encode() for s in states]

    def checker(broad: bool, warm: bool = False) -> ClearanceChecker:
        """`warm`: GJK warm-started as Pinocchio has it by default (main before the broad
        phase; each distance then depends by µm on the pair's previous poses)."""
        c = checker_for(spec, robot, broad=broad)
        assert c is not None and (c.sweep is not None) == broad
        if warm:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", DeprecationWarning)
                for r in c.world._gdata.distanceRequests:
                    r.enable_cached_gjk_guess = True
        return c

    probe = checker(True)
    for s in states:
        probe.check(s)
    assert probe.sweep is not None
    qs = [np.array(configuration_of(s).q) for s in states]
    blocks = [b"\n".join(payloads[i:i + BLOCK]) for i in range(0, n, BLOCK)]
    for label, broad, warm in (("exhaustive_warm", False, True), ("exhaustive", False, False),
                               ("broad", True, False)):
        if broad:
            distances = _timed(lambda: checker(True).sweep.check, qs)  # type: ignore[union-attr]
            exact = probe.sweep.exact / probe.sweep.checks
        else:
            distances = _timed(lambda w=warm: checker(False, w).world.distances, qs)
            exact = probe.world.n_pairs
        check = _timed(lambda b=broad, w=warm: checker(b, w).check, states)
        service = _timed(lambda b=broad, w=warm: _service_step(checker(b, w)), payloads)
        lines = _timed(lambda b=broad, w=warm: _service_block(checker(b, w), spec.id), blocks)
        out["pairs"] = probe.world.n_pairs
        out[label] = {"exact_pairs_per_state": exact,
                      "distances_us": distances / n * 1e6, "distances_per_s": n / distances,
                      "check_us": check / n * 1e6, "check_per_s": n / check,
                      "per_state_service_us": service / n * 1e6, "service_per_s": n / service,
                      "per_state_lines_us": lines / n * 1e6, "lines_per_s": n / lines}
    # The check as the service runs it, where bench/run's table reads it: the broad phase.
    out.update(out["broad"])
    out["check_speedup"] = out["exhaustive"]["check_us"] / out["broad"]["check_us"]
    out["check_speedup_vs_warm"] = out["exhaustive_warm"]["check_us"] / out["broad"]["check_us"]
    return out


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def live(spec: MissionSpec, states: list[RobotState], rate: float) -> dict:
    """`flyalong service collision` as its own process; this one publishes the spec and the
    states (paced at `rate`, then a burst flat out) and times each Clearance's return."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "FLYALONG_ZENOH_CONNECT": endpoint,
           "FLYALONG_PREFIX": "bench"}
    config = BusConfig(connect=(endpoint,), prefix="bench")
    out: dict = {}
    with Bus(config.seed()) as bus:
        proc = subprocess.Popen([sys.executable, "-m", "services.cli", "service", "collision"],
                                env=env, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            wait_for_services(bus, ("collision",), timeout=30)
            for label, pace in (("paced", rate), ("flat_out", float("inf"))):
                out[label] = _stream(bus, proc.pid, spec, states, label, pace)
        finally:
            proc.send_signal(signal.SIGTERM)
            proc.wait(timeout=10)
    return out


def _stream(bus: Bus, pid: int, spec: MissionSpec, states: list[RobotState], label: str,
            rate: float) -> dict:
    mid = f"bench-{label.replace('_', '-')}"
    payloads = [s.model_copy(update={"mission_id": mid}).model_dump_json().encode() for s in states]
    sent: dict[int, float] = {}
    got: dict[int, float] = {}
    done = threading.Event()
    inbox = bus.subscribe(bus.keys.gate(mid, "clearance"))  # the check's answers, as the kinematics gets them

    def reader() -> None:  # the subscription's queue, read on a thread of its own
        while len(got) < len(payloads):
            item = inbox.get(timeout=10)
            if item is None:
                break
            for line in lines(item.payload):
                got[decode(Clearance, line).seq] = time.perf_counter()
        done.set()

    threading.Thread(target=reader, daemon=True).start()
    bus.put(bus.keys.mission(mid, "spec"),
            MissionSpec.model_validate({**spec.model_dump(exclude_none=True), "id": mid}))
    time.sleep(0.5)  # the service builds the mission's collision world
    # A raw publisher: the payloads go out as encoded above, no encoding in the timed loop.
    publish = bus.session.declare_publisher(bus.keys.gate(mid, "state"),
                                            encoding=zenoh.Encoding("application/json"),
                                            congestion_control=zenoh.CongestionControl.BLOCK)
    cpu0, start = cpu_seconds(pid), time.perf_counter()
    for i, (p, s) in enumerate(zip(payloads, states, strict=True)):
        if rate != float("inf"):
            delay = start + i / rate - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
        sent[s.seq] = time.perf_counter()
        publish.put(p)
    sent_all = time.perf_counter()
    done.wait(timeout=60)
    end = max(got.values()) if got else time.perf_counter()
    cpu = cpu_seconds(pid) - cpu0
    publish.undeclare()
    lat = sorted((got[k] - sent[k]) * 1e3 for k in got)
    return {"rate_hz": None if rate == float("inf") else rate, "sent": len(payloads), "received": len(got),
            "median_ms": statistics.median(lat) if lat else None,
            "p99_ms": lat[int(0.99 * (len(lat) - 1))] if lat else None,
            "max_ms": lat[-1] if lat else None,
            "lag_after_last_ms": (end - sent_all) * 1e3,
            "states_per_s": len(got) / (end - start),
            "service_cpu_fraction": cpu / (end - start)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=8.0, help="simulated seconds of states")
    ap.add_argument("--rate", type=float, default=1000.0, help="paced stream rate (Hz)")
    args = ap.parse_args()
    spec = load_mission(MISSION)
    kin, states = kinematics(spec, args.seconds)
    c = core(spec, states)
    lv = live(spec, states, args.rate)
    print(f"{MISSION.name}: {c['pairs']} monitored pairs, {c['states']} states, one core, "
          f"Python {platform.python_version()}")
    print(f"  kinematics, a state every control step   {kin['states_per_s']:>9,.0f} states/s "
          f"({kin['steps_per_s']:,.0f} steps/s)")
    titles = {"exhaustive_warm": "exhaustive, GJK warm-started (as before the broad phase)",
              "exhaustive": "exhaustive, warm start off (the oracle)",
              "broad": "broad phase, warm start off (the check)"}
    for label, title in titles.items():
        r = c[label]
        print(f"  {title}: {r['exact_pairs_per_state']:.1f} of {c['pairs']} pairs exact per state")
        print(f"    distances only                         {r['distances_per_s']:>9,.0f} states/s "
              f"({r['distances_us']:.1f} us)")
        print(f"    check -> Clearance                     {r['check_per_s']:>9,.0f} states/s "
              f"({r['check_us']:.1f} us)   target: >= 30,000")
        print(f"    decode + check + encode (pydantic)     {r['service_per_s']:>9,.0f} states/s "
              f"({r['per_state_service_us']:.1f} us)")
        print(f"    a block read, checked, lines written   {r['lines_per_s']:>9,.0f} states/s "
              f"({r['per_state_lines_us']:.1f} us)   (the service's work)")
    print(f"  check -> Clearance: broad phase {c['check_speedup']:.2f}x the exhaustive check, "
          f"{c['check_speedup_vs_warm']:.2f}x the warm-started one")
    for r in lv.values():
        rate = "flat out" if r["rate_hz"] is None else f"{r['rate_hz']:.0f} Hz"
        print(f"  collision service process, {rate:>8}: {r['received']}/{r['sent']} clearances, "
              f"{r['states_per_s']:,.0f} states/s, latency median {r['median_ms']:.2f} ms "
              f"p99 {r['p99_ms']:.2f} ms max {r['max_ms']:.1f} ms, "
              f"last one {r['lag_after_last_ms']:.1f} ms after its state, "
              f"{100 * r['service_cpu_fraction']:.0f}% of a core")
    out = ROOT / "bench" / "results" / "collision.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"kinematics": kin, "core": c, "service": lv,
                               "python": platform.python_version(),
                               "machine": platform.machine()}, indent=2))
    print(f"written to {out.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
